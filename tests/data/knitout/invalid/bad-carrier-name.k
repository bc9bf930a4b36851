;!knitout-2
;;Carriers: A B
in A,B
;expect: ideal bad-carrier-name 3:4
