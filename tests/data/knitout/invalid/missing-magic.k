;knitout-2
;;Carriers: A
;expect: ideal missing-magic 1:1
