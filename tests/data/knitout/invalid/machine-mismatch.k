;!knitout-2
;;Machine: Kniterate
;;Carriers: 1 2 3 4 5 6 7 8 9 10
;expect: swg091n2 machine-mismatch 2
