;!knitout-2
;;Carriers: A
x-speed-number 16
;expect: ideal bad-extension-value 3:16
