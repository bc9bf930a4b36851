;!knitout-2
;;Carriers: 1 2 3 4 5 6 7 8 9 10
in 1
tuck + f1 1
tuck + f1 1
tuck + f1 1
tuck + f1 1
tuck + f1 1
out 1
drop f1
;expect: swg091n2 too-many-loops 8
