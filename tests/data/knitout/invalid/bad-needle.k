;!knitout-2
;;Carriers: A
knit + x1 A
;expect: ideal bad-needle 3:8
