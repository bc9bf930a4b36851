;!knitout-2
;;Carriers: A
tuck + f1 A
out A
drop f1
;expect: ideal carrier-not-in 3
