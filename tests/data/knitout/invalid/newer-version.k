;!knitout-3
;;Carriers: A
;expect: ideal newer-version 1:11
