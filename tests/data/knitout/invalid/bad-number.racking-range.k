;!knitout-2
;;Carriers: A
rack 1e300
;expect: ideal bad-number 3:6
