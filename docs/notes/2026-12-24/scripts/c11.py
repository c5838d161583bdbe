from flexarm.diagnose.proofs import prove_closed as O
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.recording import parse_recording
rec = O.case_recording(1993, 11, "open", "encoder_scale", 1.0, 2)
arm = rec["arm"]; parsed = parse_recording(rec["csv"], arm, path="x.csv")
res = diagnose(arm, parsed)
print(rec["poses"], rec["truth_entries"])
for f in res.findings: print(f.as_json())
print(res.notes)
print(res.summary)
