;!knitout-2
;;Carriers: A
inhook A
miss + f1 A
releasehook A
tuck + f2 A
out A
drop f2
;A miss moves the carrier but makes no stitch, so the hook must not let go yet.
;expect: ideal releasehook-before-stitch 5
