;!knitout-2
;;Carriers: A
rack 1 2
;expect: ideal extra-argument 3:8
