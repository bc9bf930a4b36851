;!knitout-2
;;Carriers: A
xfer f1
;expect: ideal missing-argument 3:8
