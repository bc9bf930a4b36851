;!knitout-2
;;Carriers: A
in A
in A
tuck + f1 A
out A
drop f1
;expect: ideal carrier-already-in 4
