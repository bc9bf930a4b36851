;!knitout-2
;;Carriers: A
in A
;A carrier that is never used is also still in at the end (an error, at the last line).
;expect: ideal carrier-in-not-used 3
;expect: ideal carrier-left-in 6
