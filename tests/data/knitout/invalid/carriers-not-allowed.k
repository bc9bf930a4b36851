;!knitout-2
;;Carriers: A
drop f1 A
;expect: ideal carriers-not-allowed 3:9
