import sys
try:
    from flexarm.diagnose.proofs import prove as P, generate as G
except ImportError:
    from flexarm.diagnose import prove as P, generate as G
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.recording import parse_recording
from flexarm.diagnose.report import report_text
arms = (getattr(P, "arm_set", None) or P._arm_set)()
want = int(sys.argv[1])
for idx, kind, effects, corrupt in P.plan(216, 60, 20, 16, 8, 24):
    if idx == want:
        case = G.make_case(idx, 1993, effects, corrupt=corrupt, one_sided=kind == "aliased", arm_set=arms, sparse=kind == "sparse")
        arm = arms[case.arm_name]
        sys.stdout.write(report_text(diagnose(arm, parse_recording(case.csv, arm, path=f"case-{idx}.csv"))))
