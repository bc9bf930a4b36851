;!knitout-2
;;Carriers: A
;;Width: 10
;expect: ideal unknown-header 3:3
