import sys, time
sys.path[:0] = ["/work/main", "/work/main/tests"]
from tests.test_beam import hard_arm
from flexarm.derive import beam
ei = sys.argv[1]
t = time.perf_counter()
b = beam.link_beam(hard_arm(ei).links[0], timeout=60.0)
print(ei, b.method, round(time.perf_counter() - t, 2), [n[:80] for n in b.notes])
