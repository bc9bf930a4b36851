;!knitout-2
;;Carriers: A
;;Position: Middle
;expect: ideal non-standard-position 3:13
