;!knitout-2
;;Carriers: 1 2 3 4 5 6 7 8 9 10
rack 0.5
drop f1
;expect: swg091n2 racking-fraction 3
