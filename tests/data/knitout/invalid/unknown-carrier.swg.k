;!knitout-2
;;Carriers: 1 2 3 4 5 6 7 8 9 10
in 11
tuck + f1 11
out 11
drop f1
;expect: swg091n2 unknown-carrier 3
