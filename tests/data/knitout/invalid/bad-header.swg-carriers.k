;!knitout-2
;;Carriers: 6
in 6
tuck + f1 6
out 6
drop f1
;expect: swg091n2 bad-header 2
