import sys, json
from flexarm.diagnose.proofs import prove_closed as O
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.recording import parse_recording
plan = O.plan(2, 6, 8)
want = {"shear", "nonlinear_stiffness", "encoder_scale", "transmission_error", "joint_coupling"}
for index, kind, what in plan:
    fam = O._family(kind, what)
    if fam not in want: continue
    rec = O.case_recording(1993, index, kind, what, 1.0)
    arm = rec["arm"]
    parsed = parse_recording(rec["csv"], arm, path="x.csv")
    res = diagnose(arm, parsed)
    print(index, kind, fam, rec["arm_name"], "poses", rec["poses"], "truth", rec["truth_entries"])
    for f in res.findings:
        j = f.as_json()
        print("   ", {k: j[k] for k in j if k in ("effect","joint","link","gauge","value","stderr","expression","coefficients","stderrs","grade","place")})
