;!knitout-2
;;Carriers: A B
in A B
tuck + f1 A
tuck + f2 B
out A
out B
drop f1
drop f2
;expect: ideal in-set-mismatch 4
