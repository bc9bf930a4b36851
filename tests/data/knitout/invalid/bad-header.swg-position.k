;!knitout-2
;;Carriers: 1 2 3 4 5 6 7 8 9 10
;;Position: Middle
;A bed with edges cannot place a program at an unknown position; the ideal machine only warns.
;expect: swg091n2 bad-header 3
;expect: swg091n2 non-standard-position 3:13
;expect: ideal non-standard-position 3:13
