;!knitout-2
;;Carriers: A
inhook A
tuck + f1 A
out A
drop f1
;expect: ideal out-while-hooked 5
