;!knitout-2
;;Carriers: A
rack 0.5
xfer f1 b1
;expect: ideal xfer-fractional-racking 4
