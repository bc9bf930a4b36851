;!knitout-2
;;Carriers: A
xfer f1 f2
;expect: ideal xfer-same-bed 3
