;!knitout-2
;;Carriers: 1 2 3 4 5 6 7 8 9 10
;;Gauge: 7
;expect: swg091n2 machine-mismatch 3
