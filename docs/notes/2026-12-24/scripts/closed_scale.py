import sys, time, json
from flexarm.diagnose.proofs import prove_closed as O
from flexarm.diagnose.proofs.prove import run_all
O.CLOSED_POSES_SCALE = int(sys.argv[1])
cases = O.plan(2, 6, 8)
t0 = time.perf_counter()
results = run_all(1993, cases, 2, False, 1.0, O.run_case)
summary = O.summarise(results)
print(O.table(summary)); print(O.listing(results))
print("wall", time.perf_counter() - t0, "scale", O.CLOSED_POSES_SCALE)
