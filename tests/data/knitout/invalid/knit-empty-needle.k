;!knitout-2
;;Carriers: A
in A
knit + f1 A
out A
drop f1
;expect: ideal knit-empty-needle 4
