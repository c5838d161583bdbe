import hashlib
from flexarm.diagnose.proofs import prove as P, generate as G
h = hashlib.md5()
arms = (getattr(P, "arm_set", None) or P._arm_set)()
for idx, kind, effects, corrupt in P.plan(216, 60, 20, 16, 8, 24)[::3]:
    c = G.make_case(idx, 1993, effects, corrupt=corrupt, one_sided=kind == "aliased", arm_set=arms, sparse=kind == "sparse")
    h.update("\n".join(l for l in c.csv.splitlines() if not l.startswith("# synthetic recording")).encode()); h.update(repr(c.truths).encode())
print(h.hexdigest())
