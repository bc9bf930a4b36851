;!knitout-2
;;Carriers: A
in B
tuck + f1 B
out B
drop f1
;expect: ideal unknown-carrier 3
