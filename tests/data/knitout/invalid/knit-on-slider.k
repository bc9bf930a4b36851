;!knitout-2
;;Carriers: A
in A
tuck + f1 A
knit + fs2 A
out A
drop f1
;expect: ideal knit-on-slider 5
