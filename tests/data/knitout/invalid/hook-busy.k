;!knitout-2
;;Carriers: A B
in B
tuck - f3 B
inhook A
tuck + f1 A
outhook B
releasehook A
out A
drop f1
drop f3
;expect: ideal hook-busy 7
