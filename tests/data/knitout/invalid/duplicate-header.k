;!knitout-2
;;Carriers: A
;;Gauge: 15
;;Gauge: 15
;expect: ideal duplicate-header 4:3
