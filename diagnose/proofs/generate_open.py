"""Synthetic recordings with physics OUTSIDE the vocabulary, for `flexarm prove --open-world`.

Each family is a term of the arm-file grammar (../shared/spec/arm-file.md, *Terms*) handed to the
plant (flexarm.sim.plant), which solves it inside the quasi-static equilibrium: a joint-angle
term that depends on torque is iterated with the deflections, a link-length term moves every
lever arm beyond it, a gauge term adds to what the gauges read. Nothing here touches the
diagnosis (a test checks the imports): the truth is the plant's, never the search's dictionary.

    family               quantity      at        expression (q in deg, encoder)       depends on
    transmission_error   joint_angle   joint j   A*sin(k*qj*pi/180 + ph), k in 1..3   qj
    joint_coupling       joint_angle   joint j   A*sin(qi*pi/180 + ph), i != j        qi
    nonlinear_stiffness  joint_angle   joint j   -c*tauj**3 (yields clockwise)        tauj
    encoder_scale        joint_angle   joint j   s*qj                                 qj
    thermal_expansion    link_length   link i    a*(temperature - T0)                 temperature
    drift                joint_angle   joint j   d*(sample - s0)                      sample
    gauge_thermal_drift  gauge         (i, g)    b*(temperature - T0) microstrain     temperature
    gauge_zero_offset    gauge         (i, g)    constant microstrain                 (none)
    absolute_angle       joint_angle   joint j   A*sin(phi_i*pi/180 + ph), i >= j, 2  phi_i
    hysteresis           joint_angle   joint j   -h*dir_j (the link trails the motor) dir_j

The last two (issue 22, docs/adr/0016: a cable along the arm or a counterweight; encoder-side play
or friction hysteresis) are `ROUND_TWO` families: their cases come after the nulls, so the cases
of the families before them are the same as without them. After them come issue 22's kinds of
recording (`VARIANTS`), each drawing a physics family per case: two terms at once at two joints,
a sparse recording A (20-35 poses), pose-only recordings (no gauges), and encoder noise (the
recorded angles jitter by 0.003 deg besides the quantisation; a declared noise line says `q=`);
then (`LATE_VARIANTS`) recordings whose A has gross errors in three rows, of a size a term can
hide from the named model.

Sizes: a joint or link family's largest tool-point displacement over the recording's poses is
3-10x the pose noise (log-uniform, like the concealed-effect proof); a gauge family's largest
change of the reading is 3-10x the gauge noise (what it disturbs is the strain channel and, through
the strains, the modelled deflection). The size is set on recording A and the same physics (the
same terms) makes recording B of other poses, temperatures and noise: the held-out check.

The recordings have what real ones have and no model does: encoder quantisation (0.01 deg),
noise on x, y, phi and the gauges, CSV rounding; half of them declare that noise in a
`# noise:` line (the true values), some carry an irrelevant `humidity` column, thermal families
(and a quarter of the others, nulls included) a `temperature` column.
"""
from __future__ import annotations

import io
import math
from dataclasses import dataclass, field

import numpy as np
import yaml

from flexarm.derive.armfile import load_arm, loads_arm
from flexarm.sim.plant import Plant

NOISE_POSE = 0.005             # x, y, length units (in)
NOISE_PHI_DEG = 0.02
NOISE_STRAIN_UE = 2.0          # gauges, microstrain
ENCODER_DEG = 0.01
PAYLOADS = (0.0, 2.5, 5.0, 10.0, 15.0)
T0 = 20.0                      # reference temperature of the thermal families
TEMPERATURES = (12.0, 42.0)    # a recording's temperatures are uniform in this range
VISIBLE = (3.0, 10.0)          # largest effect / noise of its channel, log-uniform

# The second arm of the concealed-effect proof (flexarm.diagnose.proofs.generate.TWO_LINK; a test checks
# that both are the same arm): a stiff aluminium link and a soft composite tube.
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
RANGES = {3: [(-20, 110), (-150, -15), (-90, 90)], 2: [(-20, 110), (-150, -15)]}

# family -> (where it acts, quantity, needs strains, needs temperature)
FAMILIES = {
    "transmission_error": ("joint", "joint_angle", False, False),
    "joint_coupling": ("joint", "joint_angle", False, False),
    "nonlinear_stiffness": ("joint", "joint_angle", False, False),
    "encoder_scale": ("joint", "joint_angle", False, False),
    "thermal_expansion": ("link", "link_length", False, True),
    "drift": ("joint", "joint_angle", False, False),
    "gauge_thermal_drift": ("gauge", "gauge", True, True),
    "gauge_zero_offset": ("gauge", "gauge", True, False),
}
ROUND_TWO = {
    "absolute_angle": ("joint", "joint_angle", False, False),
    "hysteresis": ("joint", "joint_angle", False, False),
}
ALL_FAMILIES = {**FAMILIES, **ROUND_TWO}
# Kinds of recording (issue 22 item 6), each a physics family above drawn per case: two terms at
# once at different joints; sparse (A has SPARSE_POSES poses); pose-only (no gauges recorded);
# encoder noise (the recorded angles carry ENCODER_NOISE_DEG of noise beside the quantisation,
# and a declared noise line says so: `q=`). Their cases come after ROUND_TWO's.
SPARSE_POSES = (20, 36)
# An encoder that jitters by its resolution (the sd of the 0.01 deg quantisation is 0.003 deg).
# The held-out check counts B's pose RMS in units of the pose noise: at feng3's reach 0.003 deg
# carries ~0.003 in to the tool point, so the truth itself leaves B/noise ~1.15 (0.01 deg would
# leave ~1.6, beyond the 1.5 the check allows any model).
ENCODER_NOISE_DEG = 0.003
VARIANTS = {
    "two_terms": ("transmission_error", "joint_coupling", "encoder_scale", "absolute_angle", "hysteresis"),
    "sparse": ("transmission_error", "joint_coupling", "encoder_scale", "thermal_expansion", "absolute_angle"),
    "pose_only": ("transmission_error", "joint_coupling", "nonlinear_stiffness", "encoder_scale",
                  "thermal_expansion", "drift", "absolute_angle", "hysteresis"),
    "encoder_noise": ("transmission_error", "joint_coupling", "encoder_scale", "thermal_expansion",
                      "absolute_angle", "hysteresis"),
}
# Recordings with gross errors (issue 22 item 4), a kind of its own after VARIANTS' cases (theirs
# keep their indices and draws).
LATE_VARIANTS = {
    "gross_errors": ("transmission_error", "joint_coupling", "nonlinear_stiffness", "encoder_scale",
                     "thermal_expansion", "absolute_angle", "hysteresis"),
}
KINDS = {**VARIANTS, **LATE_VARIANTS}
# Gross errors (issue 22 item 4): GROSS_ROWS rows of recording A carry one each, GROSS_SIZE times
# the noise of the channel hit: a misread x or y, an encoder glitch, a spike on one gauge. Sizes
# a term of the recording's size can hide from the named model (its residual's robust sigma is
# the term's) and that are gross beside the noise once the term is modelled.
GROSS_ROWS = 3
GROSS_SIZE = (12.0, 40.0)
PLANNED = (*ALL_FAMILIES, *KINDS)


@dataclass(frozen=True)
class Concealed:
    """Physics beyond the families above, as a caller conceals it (a test of a new dictionary
    family): `name`, where it acts (joint | link | gauge), its quantity, whether it needs strains
    or a temperature column, `expression(rng, place, n, N)` -> (expression with the coefficient
    C to be sized, the variable it depends on), the first guess of C, and whether C keeps its
    sign (else a random sign, as most families)."""
    name: str
    where: str
    quantity: str
    expression: object            # (rng, place, n, N) -> (expression with C, variable)
    strains: bool = False
    temperature: bool = False
    unit: float = 0.05
    signed: bool = False

    def spec(self) -> tuple:
        """As FAMILIES says a family: (where, quantity, needs strains, needs temperature)."""
        return (self.where, self.quantity, self.strains, self.temperature)


@dataclass
class Recorded:
    csv: str
    n_poses: int
    pose_rms_true: float      # RMS of the x, y noise actually added (what a perfect model leaves)
    gross_lines: tuple = ()   # the file lines given a gross error (the gross_errors kind)


@dataclass
class OpenCase:
    index: int
    family: str | None        # None: a null recording, nothing concealed
    arm_name: str
    place: dict               # {"joint": j} | {"link": i} | {"link": i, "gauge": g}; {} for a null
    variable: str | None      # the variable the truth depends on (q2, tau1, temperature, sample, ...)
    term: dict | None         # the truth as an arm-file `effects:` entry
    visible: float            # the truth's largest effect / noise of its channel
    strains: bool
    declared: bool            # recording carries a `# noise:` line
    columns: tuple            # extra columns
    a: Recorded = None
    b: Recorded = None        # the held-out recording of the same arm and physics
    notes: list = field(default_factory=list)
    physics: str | None = None  # the physics family (a KINDS kind draws one; else = family)
    others: tuple = ()        # a second term at once (two_terms): ((place, variable, term), ...)

    @property
    def null(self) -> bool:
        return self.family is None

    @property
    def truths(self) -> list[tuple]:
        """(place, variable, term) of every concealed term."""
        return ([(self.place, self.variable, self.term)] if self.term else []) + list(self.others)

    @property
    def terms(self) -> list[dict]:
        return [t for _, _, t in self.truths]


def arms():
    return {"feng3": load_arm("feng3"),
            "bench2": loads_arm(TWO_LINK, "bench2 (flexarm.diagnose.proofs.generate_open)")}


def with_terms(arm, entries, path="<generated truth>"):
    """The arm with `entries` (arm-file `effects:` dicts) added, read by the arm-file reader."""
    data = yaml.safe_load(arm.source_bytes.decode("utf-8")) if arm.source_bytes else {}
    data["effects"] = list(data.get("effects") or []) + list(entries)
    return loads_arm(yaml.safe_dump(data, sort_keys=False), path)


def _poses(rng, n, count):
    lo, hi = np.array(RANGES[n], dtype=float).T
    return rng.uniform(lo, hi, size=(count, n))


def _expression(rng, family, place, n, N):
    """(expression with a coefficient C to be sized, variable it depends on)."""
    if family == "transmission_error":
        j, k = place["joint"], int(rng.integers(1, 4))
        return f"C*sin({k}*q{j}*pi/180 + {rng.uniform(0, 2 * math.pi):.3f})", f"q{j}"
    if family == "joint_coupling":
        j = place["joint"]
        i = int(rng.choice([k for k in range(1, n + 1) if k != j]))
        return f"C*sin(q{i}*pi/180 + {rng.uniform(0, 2 * math.pi):.3f})", f"q{i}"
    if family == "nonlinear_stiffness":
        return f"-C*tau{place['joint']}**3", f"tau{place['joint']}"
    if family == "encoder_scale":
        return f"C*q{place['joint']}", f"q{place['joint']}"
    if family == "thermal_expansion":
        return f"C*(temperature - {T0:g})", "temperature"
    if family == "drift":
        return f"C*(sample - {N // 2})", "sample"
    if family == "gauge_thermal_drift":
        return f"C*(temperature - {T0:g})", "temperature"
    if family == "gauge_zero_offset":
        return "C", None
    if family == "absolute_angle":
        j = place["joint"]
        i = int(rng.integers(max(2, j), n + 1))
        return f"C*sin(phi{i}*pi/180 + {rng.uniform(0, 2 * math.pi):.3f})", f"phi{i}"
    if family == "hysteresis":
        return f"-C*dir{place['joint']}", f"dir{place['joint']}"
    raise ValueError(family)


def _place(rng, spec, n, gauged):
    where = spec[0]
    if where == "joint":
        return {"joint": int(rng.integers(1, n + 1))}
    if where == "link":
        return {"link": int(rng.integers(1, n + 1))}
    links = [i + 1 for i in range(n) if gauged[i]]
    return {"link": int(rng.choice(links)), "gauge": int(rng.integers(1, 3))}


def _entry(family, place, quantity, expression):
    return {"effect": family, **place, "quantity": quantity, "expression": expression}


def _solve(plant, q_deg, pay, variables):
    return plant.solve(np.radians(q_deg), pay, variables)


def _conditions(rng, n, count, payloads, temperature, humidity):
    q = _poses(rng, n, count)
    pay = rng.choice(payloads, size=count)
    var = {"sample": np.arange(1.0, count + 1)}
    if temperature:
        var["temperature"] = np.round(rng.uniform(*TEMPERATURES, size=count), 1)
    if humidity:
        var["humidity"] = np.round(rng.uniform(25.0, 75.0, size=count), 1)
    return q, pay, var


def _visible(spec, nominal_state, state):
    """Largest change the term makes, over the noise of the channel it shows in."""
    if spec[0] == "gauge":
        d = (state.strains - nominal_state.strains) * 1e6
        return float(np.nanmax(np.abs(d))) / NOISE_STRAIN_UE
    d = np.hypot(*(state.pose[:, :2] - nominal_state.pose[:, :2]).T)
    return float(np.max(d)) / NOISE_POSE


def make_case(index: int, seed: int, family: str | None = None, *, declared: bool | None = None,
              arm_set=None, size_scale: float = 1.0, concealed: Concealed | None = None,
              poses_scale: int = 1) -> OpenCase:
    """Case `index` of a run with `seed`: `family` concealed (None: a null) in recording A, the
    same physics in the held-out recording B. `declared`: whether both carry a `# noise:` line
    (None: decided by the case's own random numbers). `size_scale` multiplies the visible size.
    `concealed`: physics of no family here (`family` is then its name). `poses_scale`: that many
    times the drawn numbers of poses of A and B (the later draws differ: another case)."""
    if concealed is not None:
        family = concealed.name
    rng = np.random.default_rng([seed, index, 11])
    arm_set = arm_set or arms()
    name = "feng3" if rng.random() < 0.7 else "bench2"
    arm = arm_set[name]
    n = len(arm.links)
    nominal = Plant(arm)
    kind = family if family in KINDS else None
    physics = str(rng.choice(KINDS[kind])) if kind else family
    spec = (concealed.spec() if concealed is not None else ALL_FAMILIES[physics]) if family else None
    needs_strain, needs_temp = (spec[2], spec[3]) if family else (False, False)
    strains = needs_strain or rng.random() < 0.75
    strains = strains and kind != "pose_only"
    declared = bool(rng.random() < 0.5) if declared is None else bool(declared)
    temperature = needs_temp or rng.random() < 0.25
    humidity = rng.random() < 0.3
    payloads = rng.choice(PAYLOADS, size=int(rng.integers(3, len(PAYLOADS) + 1)), replace=False)
    count_a, count_b = (int(rng.integers(40, 121)) for _ in range(2))
    if kind == "sparse":
        count_a = int(rng.integers(*SPARSE_POSES))
    count_a, count_b = count_a * int(poses_scale), count_b * int(poses_scale)
    qa, pa, va = _conditions(rng, n, count_a, payloads, temperature, humidity)
    qb, pb, vb = _conditions(rng, n, count_b, payloads, temperature, humidity)
    columns = tuple(k for k in ("temperature", "humidity") if k in va)
    case = OpenCase(index, family, name, {}, None, None, 0.0, strains, declared, columns, physics=physics)
    truth_plant = nominal
    if family:
        st0 = _solve(nominal, qa, pa, va)
        place = _place(rng, spec, n, nominal.has_gauges)
        truths = [_sized(rng, arm, nominal, st0, qa, pa, va, physics, spec, place, index, size_scale, concealed)]
        if kind == "two_terms":
            second = str(rng.choice([f for f in KINDS[kind] if f != physics]))
            free = [j for j in range(1, n + 1) if j != place["joint"]]
            place2 = {"joint": int(rng.choice(free))}
            truths.append(_sized(rng, arm, nominal, st0, qa, pa, va, second, ALL_FAMILIES[second], place2,
                                 index, size_scale, None))
        (case.place, case.variable, case.term, case.visible), *rest = truths
        case.others = tuple((p, v, t) for p, v, t, _ in rest)
        truth_plant = Plant(with_terms(arm, case.terms))
    noisy = ENCODER_NOISE_DEG if kind == "encoder_noise" else 0.0
    gross = GROSS_ROWS if kind == "gross_errors" else 0
    case.a = _record(rng, truth_plant, qa, pa, va, strains, declared, columns, "A", noisy, gross)
    case.b = _record(rng, truth_plant, qb, pb, vb, strains, declared, columns, "B", noisy)
    return case


def _sized(rng, arm, nominal, st0, qa, pa, va, family, spec, place, index, size_scale, concealed):
    """(place, variable, term, visible) of one term of `family` at `place`, sized on A: the
    visible size of a unit coefficient, scaled to the drawn visibility (one correction step for
    the torque-dependent term, which is not linear in C)."""
    quantity = spec[1]
    template, variable = (concealed.expression(rng, place, len(arm.links), len(qa)) if concealed is not None
                          else _expression(rng, family, place, len(arm.links), len(qa)))
    target = size_scale * math.exp(rng.uniform(*np.log(VISIBLE)))
    signed = concealed.signed if concealed is not None else family in ("nonlinear_stiffness", "hysteresis")
    sign = 1.0 if signed else float(rng.choice([-1.0, 1.0]))
    coef = sign * (concealed.unit if concealed is not None else _unit(family))
    for _ in range(3):
        entry = _entry(family, place, quantity, template.replace("C", f"{coef:.6g}", 1))
        seen = _visible(spec, st0, _solve(Plant(with_terms(arm, [entry])), qa, pa, va))
        if not seen > 0:
            raise RuntimeError(f"case {index}: {family} at {place} is invisible")
        if abs(seen / target - 1.0) < 0.02:
            break
        coef *= target / seen
    return place, variable, entry, seen


def _unit(family):
    """A first guess of the coefficient, so that the sizing starts near the answer."""
    return {"nonlinear_stiffness": 1e-9, "encoder_scale": 1e-3, "thermal_expansion": 1e-3,
            "drift": 1e-3, "gauge_thermal_drift": 0.5, "gauge_zero_offset": 10.0}.get(family, 0.05)


def _record(rng, plant, q_deg, pay, var, strains, declared, columns, which, encoder_noise=0.0,
            gross=0) -> Recorded:
    st = _solve(plant, q_deg, pay, var)
    ok = np.asarray(st.converged, dtype=bool)
    N = int(ok.sum())
    q_read = q_deg[ok] + (rng.normal(0, encoder_noise, q_deg[ok].shape) if encoder_noise else 0.0)
    q_rec = np.round(q_read / ENCODER_DEG) * ENCODER_DEG
    nx, ny = rng.normal(0, NOISE_POSE, N), rng.normal(0, NOISE_POSE, N)
    x, y = st.pose[ok, 0] + nx, st.pose[ok, 1] + ny
    phi = np.degrees(st.pose[ok, 2]) + rng.normal(0, NOISE_PHI_DEG, N)
    eps = st.strains[ok] * 1e6 + rng.normal(0, NOISE_STRAIN_UE, st.strains[ok].shape)
    rows = _gross_errors(rng, gross, x, y, q_rec, eps, strains) if gross else []
    # Recording order as the file gives it: the rows the plant could not solve are gone.
    sample = var["sample"][ok]
    extra = {k: var[k][ok] for k in columns}
    out = io.StringIO()
    out.write(f"# synthetic recording {which}: flexarm.diagnose.proofs.generate_open (physics outside the vocabulary)\n")
    if declared:
        out.write(f"# noise: x={NOISE_POSE:g}, y={NOISE_POSE:g}, phi={NOISE_PHI_DEG:g}"
                  + (f", eps={NOISE_STRAIN_UE:g}" if strains else "")
                  + (f", q={encoder_noise:g}" if encoder_noise else "") + "\n")
    n = q_rec.shape[1]
    cols = ["sample"] + [f"q{i + 1}" for i in range(n)]
    if strains:
        cols += [f"eps{i + 1}_{g + 1}" for i in range(n) for g in range(2)]
    cols += ["payload", "x", "y", "phi", *columns]
    out.write(",".join(cols) + "\n")
    for r in range(N):
        vals = [f"{sample[r]:g}"] + [f"{v:.2f}" for v in q_rec[r]]
        if strains:
            vals += [f"{v:.2f}" for v in eps[r].ravel()]
        vals += [f"{pay[ok][r]:g}", f"{x[r]:.4f}", f"{y[r]:.4f}", f"{phi[r]:.4f}"]
        vals += [f"{extra[k][r]:g}" for k in columns]
        out.write(",".join(vals) + "\n")
    first = 3 + int(bool(declared))       # the file line of the first row, after the comments and header
    return Recorded(out.getvalue(), N, float(np.sqrt(np.mean(np.concatenate([nx, ny]) ** 2))),
                    tuple(sorted(first + int(r) for r in rows)))


def _gross_errors(rng, count, x, y, q_rec, eps, strains) -> list[int]:
    """A gross error in each of `count` rows, in place (GROSS_SIZE times its channel's noise);
    the rows."""
    rows = [int(r) for r in rng.choice(len(x), size=count, replace=False)]
    for r in rows:
        size = rng.uniform(*GROSS_SIZE) * rng.choice([-1.0, 1.0])
        kind = int(rng.integers(3 if strains else 2))
        if kind == 0:
            (x if rng.random() < 0.5 else y)[r] += size * NOISE_POSE          # a misread position
        elif kind == 1:
            q_rec[r, rng.integers(q_rec.shape[1])] += round(size * ENCODER_DEG, 2)   # an encoder glitch
        else:
            eps[r, rng.integers(eps.shape[1]), rng.integers(2)] += size * NOISE_STRAIN_UE   # a gauge spike
    return rows
