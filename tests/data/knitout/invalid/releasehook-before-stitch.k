;!knitout-2
;;Carriers: A
inhook A
releasehook A
tuck + f1 A
out A
drop f1
;expect: ideal releasehook-before-stitch 4
