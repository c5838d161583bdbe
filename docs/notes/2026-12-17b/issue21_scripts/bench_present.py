"""md5 of what the presentation writes (report, --improved both ways, --plot) on the digest cases."""
import hashlib, json, sys, tempfile, pathlib
try:
    from flexarm.diagnose.proofs import prove as P, prove_open as PO, generate as G, generate_open as GO
except ImportError:
    from flexarm.diagnose import prove as P, prove_open as PO, generate as G, generate_open as GO
from flexarm.diagnose.diagnosis import diagnose
from flexarm.diagnose.recording import parse_recording
from flexarm.diagnose.report import report_text
from flexarm.diagnose.improved import write_improved
from flexarm.diagnose.plot import plot

def md5(b):
    return hashlib.md5(b if isinstance(b, bytes) else b.encode()).hexdigest()[:10]

def show(name, arm, rec):
    res = diagnose(arm, rec)
    tmp = pathlib.Path(tempfile.mkdtemp())
    write_improved(arm, res, tmp / "a.yaml"); write_improved(arm, res, tmp / "b.yaml", tentative=True)
    plot(res, tmp / "p.png")
    print(name, md5(json.dumps(res.as_json(), sort_keys=True, default=str)), md5(report_text(res).replace("/work/main/", "/R/").replace("/work/i21b/", "/R/")),
          md5((tmp / "a.yaml").read_text()), md5((tmp / "b.yaml").read_text()), md5((tmp / "p.png").read_bytes()),
          len(res.findings), sum(1 for f in res.findings if getattr(f, "entered", 1) is None), flush=True)

arms = (getattr(P, "arm_set", None) or P._arm_set)()
for idx, kind, effects, corrupt in [c for c in P.plan(216, 60, 20, 16, 8, 24) if c[0] in (0, 1, 5, 6, 10, 216, 300, 310, 320)]:
    case = G.make_case(idx, 1993, effects, corrupt=corrupt, one_sided=kind == "aliased", arm_set=arms, sparse=kind == "sparse")
    show(f"{kind}-{idx}", arms[case.arm_name], parse_recording(case.csv, arms[case.arm_name], path=f"case-{idx}.csv"))
oarms = (getattr(PO, "arm_set", None) or PO._arm_set)()
for idx, fam, declared in PO.plan(int(sys.argv[1]) if len(sys.argv) > 1 else 1, 2):
    case = GO.make_case(idx, 1993, fam, declared=declared, arm_set=oarms)
    show(f"open-{fam}-{idx}", oarms[case.arm_name], parse_recording(case.a.csv, oarms[case.arm_name], path=f"open-{idx}-A.csv"))
