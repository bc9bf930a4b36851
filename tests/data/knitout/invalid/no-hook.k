;!knitout-2
;;Carriers: 1 2 3 4 5 6
inhook 1
tuck + f1 1
out 1
drop f1
;expect: kniterate no-hook 3
