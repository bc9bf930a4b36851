;!knitout-2
;;Carriers: A
;;X-Colour: red
x-frobnicate 1 2
;expect: ideal unsupported-extension 3:3
;expect: ideal unsupported-extension 4:1
