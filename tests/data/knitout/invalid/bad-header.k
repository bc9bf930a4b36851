;!knitout-2
;;Carriers: A
;;Gauge: fifteen
;expect: ideal bad-header 3:10
