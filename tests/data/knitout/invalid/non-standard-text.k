;!knitout-2 trailing
;;Carriers: A
;expect: ideal non-standard-text 1:12
