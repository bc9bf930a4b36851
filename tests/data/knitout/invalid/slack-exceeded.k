;!knitout-2
;;Carriers: 1 2 3 4 5 6 7 8 9 10
in 1
tuck + f1 1
tuck + f2 1
out 1
xfer f2 b2
rack 4
drop f1
drop b2
;expect: swg091n2 slack-exceeded 8
