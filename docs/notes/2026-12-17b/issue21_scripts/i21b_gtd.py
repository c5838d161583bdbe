import json, sys
import os
if "57b5ba5" in os.environ.get("PYTHONPATH", ""):
    from flexarm.diagnose import prove_open as P
else:
    from flexarm.diagnose.proofs import prove_open as P
print(P.__file__, flush=True)
cases = [(int(a), b == "True") for a, b in (s.split(":") for s in sys.argv[1].split(","))]
for idx, declared in cases:
    r = P.run_case(1993, idx, "gauge_thermal_drift", declared)
    print(idx, round(r["held_out_ratio"], 6), json.dumps(r["findings"], sort_keys=True)[:200], flush=True)
