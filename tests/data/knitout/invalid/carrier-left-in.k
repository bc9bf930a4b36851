;!knitout-2
;;Carriers: A
in A
tuck + f1 A
drop f1
;The end-of-program checks report at the last line of the file: the line below.
;expect: ideal carrier-left-in 7
