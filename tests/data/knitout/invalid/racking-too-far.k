;!knitout-2
;;Carriers: 1 2 3 4 5 6 7 8 9 10
rack 9
xfer f10 b1
;expect: swg091n2 racking-too-far 3
