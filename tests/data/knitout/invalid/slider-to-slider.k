;!knitout-2
;;Carriers: A
xfer fs1 bs1
;expect: ideal slider-to-slider 3
