"""Synthetic recordings with one effect concealed, for `flexarm prove`.

The effect is put in as physics: an `armfile.Effect` handed to the plant (flexarm.sim.plant),
which solves the joint spring, the dead band, the shear term, the extra weight or the tilted
gravity inside its equilibrium. Nothing here calls the diagnosis' effect library or Jacobians.
The recording then gets what a real one has and the diagnosis does not model: encoder
quantisation (0.01 deg), noise on x, y, phi and the gauges, rounding in the CSV text.
"""
from __future__ import annotations

import io
import math
from dataclasses import dataclass

import numpy as np

from flexarm.derive.armfile import Effect, load_arm, loads_arm
from flexarm.sim.plant import Plant
from flexarm.vocabulary import REGISTRY

NOISE_STRAIN = 2e-6            # gauges, strain
NOISE_POSE = 0.005             # x, y, length units
NOISE_PHI_DEG = 0.02
ENCODER_DEG = 0.01             # encoder resolution
PAYLOADS = (0.0, 2.5, 5.0, 10.0, 15.0)
POSES = (40, 120)              # poses of a recording (inclusive range)
SPARSE_POSES = (20, 35)        # a sparse recording: fewer poses ...
SPARSE_NOISE = 2.0             # ... and this many times the noise on x, y, phi and the gauges

# A second, two-link arm unlike feng3: a stiffer aluminium link and a soft composite tube.
TWO_LINK = """
name: bench2
units: {length: in, force: lbf, angle: deg}
links:
  - length: 24.0
    EI: 610000.0
    weight_per_length: 0.09
    tip_weight: 1.5
    gauges: [{at: 4.0, offset: 0.55}, {at: 16.0, offset: 0.55}]
  - length: 26.0
    EI: 120000.0
    weight_per_length: 0.02
    gauges: [{at: 4.0, offset: 0.45}, {at: 17.0, offset: 0.45}]
"""

# Joint ranges (deg) that keep the elbow up, as the thesis' experiments do.
RANGES = {3: [(-20, 110), (-150, -15), (-90, 90)], 2: [(-20, 110), (-150, -15)]}

# Every effect of the vocabulary with a proof size (flexarm.vocabulary: (low, high) of the visible
# size, log-uniform; signed effects get a random sign; `per` says what the visible size is of).
EFFECTS = tuple(name for name, k in REGISTRY.items() if k.proof_size is not None)


@dataclass
class Case:
    index: int
    arm_name: str
    truths: tuple                 # the concealed Effects; () for a null recording
    csv: str
    n_poses: int
    strains: bool
    corrupted: int = 0
    one_sided: bool = False

    @property
    def truth(self):
        return self.truths[0] if self.truths else None


def arms():
    return {"feng3": load_arm("feng3"), "bench2": loads_arm(TWO_LINK, "bench2 (flexarm.diagnose.proofs.generate)")}


def _poses(rng, n_links, count, widen=None):
    lo, hi = np.array(RANGES[n_links], dtype=float).T
    if widen is not None:
        # A joint's torque changes sign only when what it carries swings past the vertical.
        lo[widen - 1] -= 90.0
        hi[widen - 1] += 90.0
    return rng.uniform(lo, hi, size=(count, n_links))


def _both_signs(rng, plant, joint, count, payloads):
    """Poses with the torque at `joint` of both signs, at least a third on each side."""
    n = plant.n
    pool = _poses(rng, n, 6 * count, widen=joint)
    pay = rng.choice(payloads, size=len(pool))
    tau = plant.solve(np.radians(pool), pay).tau[:, joint - 1]
    pos, neg = np.flatnonzero(tau > 0), np.flatnonzero(tau < 0)
    k = max(count // 3, 1)
    if len(pos) < k or len(neg) < k:
        return None
    take_pos = rng.choice(pos, size=min(len(pos), count - k), replace=False)
    rest = min(count - len(take_pos), len(neg))
    take = np.concatenate([take_pos, rng.choice(neg, size=rest, replace=False)])
    return pool[take], pay[take]


def _place(rng, effect, n, taken):
    for _ in range(100):
        where = {}
        for k in REGISTRY[effect].where:
            where[k] = int(rng.integers(1, (2 if k == "gauge" else n) + 1))
        key = (effect, tuple(sorted(where.items())))
        if key not in taken:
            taken.add(key)
            return where
    raise RuntimeError(f"no free place for {effect}")


def _one_side(rng, plant, joint, count, payloads):
    """Poses whose torque at `joint` never changes sign: a backlash there looks like an offset."""
    pool = _poses(rng, plant.n, 6 * count)
    pay = rng.choice(payloads, size=len(pool))
    tau = plant.solve(np.radians(pool), pay).tau[:, joint - 1]
    side = np.flatnonzero(tau > 0) if np.sum(tau > 0) >= np.sum(tau < 0) else np.flatnonzero(tau < 0)
    take = rng.choice(side, size=min(count, len(side)), replace=False)
    return pool[take], pay[take]


def make_case(index: int, seed: int, effects=(), *, corrupt: int = 0, one_sided: bool = False,
              arm_set=None, size_scale: float = 1.0, sparse: bool = False, poses_scale: int = 1) -> Case:
    """Recording `index` of a run with `seed`, with the named effects concealed (none: null).

    `one_sided`: a backlash among the effects gets poses whose torque keeps one sign.
    `size_scale` shrinks (or grows) every effect's size range, to find the detection limit.
    `sparse`: SPARSE_POSES poses at SPARSE_NOISE times the noise (the same draws otherwise).
    `poses_scale`: that many times the drawn number of poses (a calibration-length recording;
    the draws after the count then differ: another case of the same kind)."""
    effects = (effects,) if isinstance(effects, str) else tuple(e for e in (effects or ()) if e)
    rng = np.random.default_rng([seed, index])
    arm_set = arm_set or arms()
    name = "feng3" if rng.random() < 0.7 else "bench2"
    arm = arm_set[name]
    n = len(arm.links)
    # A gauge gain is invisible without recorded strains; otherwise a quarter are pose-only.
    strains = "gauge_gain" in effects or rng.random() < 0.75
    lo, hi = SPARSE_POSES if sparse else POSES
    count = int(rng.integers(lo, hi + 1)) * int(poses_scale)
    noise = SPARSE_NOISE if sparse else 1.0
    nominal = Plant(arm)
    payloads = rng.choice(PAYLOADS, size=int(rng.integers(3, len(PAYLOADS) + 1)), replace=False)
    taken = set()
    places = [_place(rng, e, n, taken) for e in effects]
    backlash = [w["joint"] for e, w in zip(effects, places) if e == "joint_backlash"]
    if backlash and one_sided:
        q_deg, pay = _one_side(rng, nominal, backlash[0], count, payloads)
    elif backlash:
        got = _both_signs(rng, nominal, backlash[0], count, payloads)
        if got is None:
            raise RuntimeError("no poses on both sides of the torque sign")
        q_deg, pay = got
    else:
        q_deg = _poses(rng, n, count)
        pay = rng.choice(payloads, size=count)
    st = nominal.solve(np.radians(q_deg), pay)
    truths = _truths(rng, effects, places, st, nominal, arm, size_scale)
    plant = Plant(arm, effects=truths)
    st = plant.solve(np.radians(q_deg), pay)
    ok = np.asarray(st.converged, dtype=bool)
    q_deg, pay = q_deg[ok], pay[ok]
    pose, eps = st.pose[ok], st.strains[ok]
    N = len(q_deg)
    q_rec = np.round(q_deg / ENCODER_DEG) * ENCODER_DEG
    x = pose[:, 0] + rng.normal(0, noise * NOISE_POSE, N)
    y = pose[:, 1] + rng.normal(0, noise * NOISE_POSE, N)
    phi = np.degrees(pose[:, 2]) + rng.normal(0, noise * NOISE_PHI_DEG, N)
    e = (eps + rng.normal(0, noise * NOISE_STRAIN, eps.shape)) * 1e6
    if corrupt:
        _corrupt(rng, corrupt, n, strains, x, y, q_rec, e)
    return Case(index, name, tuple(truths), csv_text(q_rec, e if strains else None, pay, x, y, phi), N, strains,
                corrupt, one_sided)


def _truths(rng, effects, places, st, nominal, arm, size_scale) -> list:
    """Each concealed effect with a size drawn from its proof range, made visible: a yield per
    torque or a shear flexibility is sized by what it does at the largest torque or shear."""
    truths = []
    for effect, where in zip(effects, places):
        lo, hi, signed, per = REGISTRY[effect].proof_size
        size = size_scale * math.exp(rng.uniform(math.log(lo), math.log(hi)))
        if signed and rng.random() < 0.5:
            size = -size
        if per == "tau":
            size = size / float(np.max(np.abs(st.tau[:, where["joint"] - 1])))
        elif per == "shear":
            i = where["link"] - 1
            w = nominal.beams[i]
            v = st.loads[:, i, 0] * arm.links[i].length + st.loads[:, i, 2] * w.moment
            size = size / float(np.max(np.abs(v)))
        truths.append(Effect(effect, size, **where))
    return truths


def _corrupt(rng, corrupt, n, strains, x, y, q_rec, e) -> None:
    """Gross errors in `corrupt` rows, in place: a misread position, an encoder glitch, a swapped gauge lead."""
    N = len(x)
    rows = rng.choice(N, size=corrupt, replace=False)
    for r in rows:
        kind = rng.integers(3)
        if kind == 0:
            x[r] += rng.choice([-1, 1]) * rng.uniform(0.3, 2.0)      # a misread position
        elif kind == 1:
            q_rec[r, rng.integers(n)] += rng.choice([-1, 1]) * rng.uniform(2, 10)   # an encoder glitch
        elif strains:
            e[r, rng.integers(n), rng.integers(2)] *= -1                    # a swapped gauge lead
        else:
            y[r] += rng.choice([-1, 1]) * rng.uniform(0.3, 2.0)


def csv_text(q, eps, pay, x, y, phi) -> str:
    N, n = q.shape
    out = io.StringIO()
    out.write("# synthetic recording: flexarm.diagnose.proofs.generate (effect concealed)\n")
    cols = ["sample"] + [f"q{i + 1}" for i in range(n)]
    if eps is not None:
        cols += [f"eps{i + 1}_{g + 1}" for i in range(n) for g in range(2)]
    cols += ["payload", "x", "y", "phi"]
    out.write(",".join(cols) + "\n")
    for r in range(N):
        vals = [str(r + 1)] + [f"{v:.2f}" for v in q[r]]
        if eps is not None:
            vals += [f"{v:.2f}" for v in eps[r].ravel()]
        vals += [f"{pay[r]:g}", f"{x[r]:.4f}", f"{y[r]:.4f}", f"{phi[r]:.4f}"]
        out.write(",".join(vals) + "\n")
    return out.getvalue()
