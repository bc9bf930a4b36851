;!knitout-2
;;Carriers: A
in A
tuck + f1 A
out A
;expect: ideal loops-left-on-needles 6
