import sys
from flexarm.diagnose.proofs import prove_closed as PC
from flexarm.diagnose.recording import parse_recording
want=[int(a) for a in sys.argv[1:]]
for idx,kind,what in PC.plan(2,6,8):
    if idx in want and kind in ("named","open","pair"):
        rec=PC._recording(1993,idx,kind,what,1.0)
        arm=rec["arm"]
        print(idx,kind,what,rec["truth_entries"],"\n   ->",PC.refit_truth(arm,parse_recording(rec["csv"],arm,path="x.csv"),rec["truth_entries"]))
