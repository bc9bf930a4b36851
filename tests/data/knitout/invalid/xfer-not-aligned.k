;!knitout-2
;;Carriers: A
xfer f1 b2
;expect: ideal xfer-not-aligned 3
