import sys, json
from flexarm.diagnose.proofs import prove_closed as PC
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.recording import parse_recording
seed=1993
plan = PC.plan(2,6,8)
want = [int(a) for a in sys.argv[1:]]
for idx,kind,what in [p for p in plan if p[0] in want and p[1] in (sys.argv[0] and ("open","named"))]:
    rec = PC._recording(seed, idx, kind, what, float(__import__("os").environ.get("SCALE", "1")))
    arm = rec["arm"]
    r = parse_recording(rec["csv"], arm, path="x.csv")
    res = diagnose(arm, r)
    print("==", idx, kind, what, rec["arm_name"], rec["poses"], "truth", rec["truth_entries"])
    print("  noise", res.noise, "before", res.rms_before, "after", res.rms_after, "held", res.held_out)
    for f in res.findings:
        print("  F", {k: f.as_json().get(k) for k in ("effect","joint","link","expression","value","stderr","strength","tentative","delta_ebic")})
    for n in res.notes: print("  note", n)
