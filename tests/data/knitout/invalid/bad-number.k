;!knitout-2
;;Carriers: A
rack 1/2
;expect: ideal bad-number 3:6
