;!knitout-2
in A
tuck + f1 A
out A
drop f1
;expect: ideal missing-carriers-header 1
