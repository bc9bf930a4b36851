;!knitout-2
;;Carriers: A
in A
miss + f1 A
out A
;expect: ideal out-never-stitched 5
