;!knitout-2
;;Carriers: A
in A
tuck + f1 A
releasehook A
out A
drop f1
;expect: ideal releasehook-without-inhook 5
