;!knitout-2
;;Carriers: 1 2 3 4 5 6 7 8 9 10
drop f0
drop f540
;expect: swg091n2 needle-out-of-range 4
