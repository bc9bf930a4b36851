;!knitout-2
;;Carriers: 1 2 3 4 5 6
in 3
tuck - f10 3
tuck - f8 3
out 3
drop f8
drop f10
;expect: kniterate first-pass-leftward 4
