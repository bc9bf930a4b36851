;!knitout-2
;;Carriers: 1 2 3 4 5 6
in 1 2
tuck + f1 1 2
out 1 2
drop f1
;expect: kniterate too-many-carriers 4
