;!knitout-2
;;Carriers: A
in A A
;expect: ideal duplicate-carrier 3:6
