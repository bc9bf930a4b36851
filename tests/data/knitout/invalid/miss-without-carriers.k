;!knitout-2
;;Carriers: A
miss + f1
;expect: ideal miss-without-carriers 3
