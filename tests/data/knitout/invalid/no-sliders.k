;!knitout-2
;;Carriers: 1 2 3 4 5 6
xfer f1 bs1
;expect: kniterate no-sliders 3
