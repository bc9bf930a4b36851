;!knitout-2
;;Carriers: A
knit * f1 A
;expect: ideal bad-direction 3:6
