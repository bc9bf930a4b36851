;!knitout-2
in 1
tuck + f1 1
out 1
drop f1
;expect: swg091n2 bad-header 1
;expect: swg091n2 missing-carriers-header 1
