;!knitout-2
;;Carriers: A
out A
;expect: ideal out-not-in 3
