import hashlib, collections, numpy as np
from flexarm.runtime import statics as S
from flexarm.sim import lockstep as L
seen = collections.Counter(); poses = collections.Counter()
def key(m, q, p):
    h = hashlib.sha1()
    for name in S._PER_POSE + ("compliance", "cw"):
        h.update(np.ascontiguousarray(getattr(m, name)).tobytes())
    h.update(np.ascontiguousarray(q).tobytes()); h.update(np.ascontiguousarray(np.asarray(p, float)).tobytes())
    return h.hexdigest()
oeq, oone = S.equilibria, S.equilibrium
def eqs(models, qs, payloads, **k):
    for m, q, p in zip(models, qs, payloads):
        kk = key(m, q, p); seen[kk] += 1; poses[kk] = len(q)
    return oeq(models, qs, payloads, **k)
def one(m, q, p, **k):
    if np.ndim(q) == 2 and S.together(m):
        kk = key(m, q, p); seen[kk] += 1; poses[kk] = len(q)
    return oone(m, q, p, **k)
L.equilibria = eqs; L.equilibrium = one
from flexarm.diagnose.proofs import prove as P
res = P.run_all(1993, P.plan(0, 0, 0, 0, 0, 3), jobs=1, progress=False)
tot = sum(seen.values()); uniq = len(seen)
print("problems", tot, "unique", uniq, "pose-solves", sum(poses[k]*n for k, n in seen.items()), "unique pose-solves", sum(poses.values()))
print(collections.Counter(seen.values()).most_common(8))
