"""CPU time and a digest of diagnose() on a few prove cases (named + open world)."""
import hashlib, json, sys, time
from flexarm.diagnose.proofs import prove as P, prove_open as PO, generate as G, generate_open as GO
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.recording import parse_recording
cases = [c for c in P.plan(216, 60, 20, 16, 8, 24) if c[0] in (0, 1, 5, 6, 10, 216, 300, 310, 320)]
out = []
t_all = time.process_time()
for idx, kind, effects, corrupt in cases:
    arms = (getattr(P, "arm_set", None) or P._arm_set)()
    case = G.make_case(idx, 1993, effects, corrupt=corrupt, one_sided=kind == "aliased", arm_set=arms, sparse=kind == "sparse")
    arm = arms[case.arm_name]
    rec = parse_recording(case.csv, arm, path=f"case-{idx}.csv")
    t = time.process_time(); res = diagnose(arm, rec); t = time.process_time() - t
    d = hashlib.md5(json.dumps(res.as_json(), sort_keys=True, default=str).encode()).hexdigest()[:10]
    print(kind, idx, f"{t:.2f}s", d, flush=True)
for idx, fam, declared in PO.plan(1, 2):
    arms = (getattr(PO, "arm_set", None) or PO._arm_set)()
    case = GO.make_case(idx, 1993, fam, declared=declared, arm_set=arms)
    arm = arms[case.arm_name]
    rec = parse_recording(case.a.csv, arm, path=f"open-{idx}-A.csv")
    t = time.process_time(); res = diagnose(arm, rec); t = time.process_time() - t
    d = hashlib.md5(json.dumps(res.as_json(), sort_keys=True, default=str).encode()).hexdigest()[:10]
    print("open", fam, idx, f"{t:.2f}s", d, flush=True)
print("total", f"{time.process_time() - t_all:.1f}s")
