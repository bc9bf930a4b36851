;!knitout-2
;;Carriers: 1 2 3 4 5 6 7 8 9 10
inhook 1
tuck - f10 1
tuck - f8 1
tuck + f12 1
releasehook 1
out 1
drop f8
drop f10
drop f12
;expect: swg091n2 hook-interference 6
