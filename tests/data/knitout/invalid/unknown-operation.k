;!knitout-2
;;Carriers: A
frob f1
;expect: ideal unknown-operation 3:1
