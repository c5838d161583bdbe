"""The deflection compensation loop of thesis Fig. 13, on the generated kinematics.

One control step: strains -> deflections (Z constants) -> forward kinematics with the deflections
-> error against the target (eq. 5.1) -> inside the tolerance: done; else inverse kinematics with
the current deflections -> a new joint command. `Controller.run` repeats the step against a
`sense(q_cmd) -> (q_measured, strains)` callback (the plant, or a real arm) until it ends.

`runtime/c/controller.c` is the same step in C99; a test drives both with the same strains and
requires the same commands and iteration counts, so any change here is mirrored there.

Predictive variant (beyond the thesis): instead of reusing the current deflections at the new
configuration, estimate the payload from the strains and predict how the deflections *change*
between the current and the commanded configuration with the nominal statics
(flexarm.runtime.statics): D_pred(q') = D_measured + D_model(q') - D_model(q_now). The model
only supplies the change, so its errors are still corrected by the measured deflections.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexarm import conventions as cv
from flexarm import tolerances as tol
from flexarm.runtime.kinematics import Kinematics, NoConvergence, NonFinite, Unreachable
from flexarm.status import Status   # the one enumeration (C: fa_status), named here too
from flexarm.vocabulary import history_joint


def deflections(Z, strains, q, gravity):
    """(D, dth) of every link from its two strains (dimensionless) and the encoder angles.

    c_i = g . n_i needs the root angle of link i, which depends on the tip rotations of the
    links before it: computed link by link from the base.
    """
    Z = np.asarray(Z, dtype=float)
    strains = np.asarray(strains, dtype=float)
    q = np.asarray(q, dtype=float)
    n = len(q)
    D = np.zeros(n)
    dth = np.zeros(n)
    phi = 0.0
    for i in range(n):
        phi = phi + q[i] - (dth[i - 1] if i else 0.0)
        c = cv.transverse_share(gravity, phi)
        e1, e2 = strains[i]
        D[i] = Z[i, 0] * e1 + Z[i, 1] * e2 + Z[i, 2] * c
        dth[i] = Z[i, 3] * e1 + Z[i, 4] * e2 + Z[i, 5] * c
    return D, dth


def pose_error(pose, target, orientation, reach) -> float:
    """Eq. (5.1) made unit-free: sqrt(dx^2 + dy^2 + (reach dphi)^2), phi in rad and wrapped (the
    orientation error as the arc it sweeps at the arm's reach, flexarm.tolerances); no phi for
    2-link arms. In the arm's length unit."""
    dx = pose[0] - target[0]
    dy = pose[1] - target[1]
    if not orientation:
        return math.sqrt(dx * dx + dy * dy)
    dp = reach * math.remainder(pose[2] - target[2], 2 * math.pi)
    return math.sqrt(dx * dx + dy * dy + dp * dp)


@dataclass
class Step:
    status: Status
    q_cmd: np.ndarray
    error: float
    pose: np.ndarray
    D: np.ndarray
    dth: np.ndarray


@dataclass
class Result:
    status: Status
    q: np.ndarray                 # the last command (the converged one when CONVERGED)
    iterations: int               # compensating commands issued
    error: float
    pose: np.ndarray              # the pose the controller believes it reached
    history: list = field(default_factory=list)


class Controller:
    """Fig. 13 for one arm: Z constants (n x 6, changeable at run time), gravity, branch.
    `tolerance` (the arm's length unit; default POSE_TOLERANCE_REL of the reach, the sum of the
    link lengths) bounds `pose_error`, whose orientation part is scaled by the same reach."""

    def __init__(self, kinematics: Kinematics, Z, gravity=cv.DEFAULT_GRAVITY, branch=-1,
                 tolerance=None, max_iterations=tol.MAX_CONTROL_ITERATIONS,
                 predictor=None):
        self.kin = kinematics
        self.Z = np.array(Z, dtype=float).reshape(kinematics.n, 6)
        self.gravity = tuple(float(v) for v in gravity)
        self.branch = int(branch)
        self.reach = float(sum(kinematics.lengths))
        self.tolerance = tol.POSE_TOLERANCE_REL * self.reach if tolerance is None else float(tolerance)
        self.max_iterations = int(max_iterations)
        self.predictor = predictor
        self.target = None
        self.iterations = 0
        # Run-time inputs of an arm derived with effects (payload, recording columns): given to
        # step/run as keywords; payload defaults to the arm file's (docs/adr/0014).
        self.inputs = kinematics.inputs
        self.input_values = {"payload": kinematics.default_payload} if "payload" in self.inputs else {}
        # History inputs dir{j} (docs/adr/0016): the direction of the controller's own last move
        # of joint j, which it keeps itself (0: unknown until it moves; set_inputs may give it)
        self.history = tuple((k, history_joint(k) - 1) for k in self.inputs if history_joint(k))
        self.input_values.update({k: 0.0 for k, _ in self.history})

    @classmethod
    def from_generated(cls, name, predictive: bool = False, **kw) -> "Controller":
        """The controller of arm `name` from generated/<name>/ alone (kinematics.py, params.py):
        numpy and the generated code, nothing symbolic. `name` may be the folder `flexarm derive`
        wrote, anywhere (flexarm.runtime.locate). `kw`: branch, tolerance, statics, ..."""
        from flexarm.runtime import kinematics as rk
        from flexarm.runtime import params as rp
        return cls.from_params(rk.load(name), rp.load(name), predictive, **kw)

    @classmethod
    def from_params(cls, kinematics: Kinematics, params, predictive: bool = False, statics=None,
                    **kw) -> "Controller":
        """From an arm's `flexarm.runtime.params.Params`; `predictive` adds the Predictor on the
        nominal statics of the same params. `statics` (default the arm file's, params.statics):
        `second-order` gives flexarm.runtime.second_order.SecondOrderController."""
        if (params.statics if statics is None else statics) == "second-order":
            from flexarm.runtime.second_order import SecondOrderController
            return SecondOrderController.from_params(kinematics, params, predictive, **kw)
        pred = Predictor(params.static_model(), params.sensitivity) if predictive else None
        kw.setdefault("tolerance", params.tolerance)
        return cls(kinematics, params.require_Z(), params.gravity, predictor=pred, **kw)

    def rigid_command(self, target, **inputs) -> np.ndarray:
        """Rigid-body IK (zero deflections): the thesis' 'without compensation' command (with an
        arm's effects: its joint map and lengths at the run-time inputs)."""
        if inputs:
            self.set_inputs(**inputs)
        z = np.zeros(self.kin.n)
        return self.kin.ik(np.asarray(target, dtype=float), z, z, self.branch, **self._inputs())

    def set_inputs(self, **values):
        """Values of the arm's run-time inputs (e.g. temperature=21.3, payload=10) for the next
        steps; an input this arm does not take is an error."""
        unknown = sorted(set(values) - set(self.inputs))
        if unknown:
            raise ValueError(f"arm inputs are {self.inputs or '(none)'}; not {', '.join(unknown)}")
        self.input_values.update({k: float(v) for k, v in values.items()})

    def _inputs(self) -> dict:
        missing = [k for k in self.inputs if k not in self.input_values]
        if missing:
            raise ValueError(f"the arm's generated code needs input {missing[0]!r} "
                             f"(step(..., {missing[0]}=value) or run(..., {missing[0]}=value))")
        return {k: self.input_values[k] for k in self.inputs}

    def reset(self, target):
        self.target = np.array(target, dtype=float)
        if self.target.shape == (2,):
            self.target = np.append(self.target, 0.0)
        self.iterations = 0

    def step(self, q_meas, strains, **inputs) -> Step:
        """q_meas (n,) rad, the encoder angles; strains (n, 2) per link as the gauges read them, or
        flat (2n,) as the C controller takes them; `inputs`: values of the arm's run-time inputs
        (see set_inputs), kept for later steps."""
        if inputs:
            self.set_inputs(**inputs)
        values = self._inputs()
        q_meas = np.asarray(q_meas, dtype=float)
        strains = np.asarray(strains, dtype=float)
        n = self.kin.n
        if q_meas.shape != (n,):
            raise ValueError(f"q_meas: expected {n} joint angles, got shape {q_meas.shape}")
        if strains.size != 2 * n or strains.shape not in ((n, 2), (2 * n,)):
            raise ValueError(f"strains: expected two per link, shape ({n}, 2) or ({2 * n},), got {strains.shape}")
        strains = strains.reshape(n, 2)
        nan = np.full(n, np.nan)
        if not (np.all(np.isfinite(q_meas)) and np.all(np.isfinite(strains))
                and all(math.isfinite(v) for v in values.values())):
            return Step(Status.NONFINITE, q_meas, math.nan, np.full(3, np.nan), nan, nan)
        got = self.read(q_meas, strains)
        if isinstance(got, Step):
            return got
        return self.command(q_meas, strains, *got)

    def read(self, q_meas, strains):
        """(D, dth, shift) from finite strains at q_meas through the Z constants; shift None: the
        chords are the kinematics' lengths. A controller of other statics (flexarm.runtime.
        second_order) reads them otherwise, or returns the Step that ends this one. An arm with
        effects: see _effects_deflections."""
        if self.kin.has_effects:
            return (*self._effects_deflections(q_meas, strains, self._inputs()), None)
        D, dth = deflections(self.Z, strains, q_meas, self.gravity)
        return D, dth, None

    def _effects_deflections(self, q_meas, strains, inputs):
        """(D, dth) of an arm with effects: the readings' terms and gains come off first, and the
        deflections take the true joint angles' root angles, which depend on the torques and so
        on the deflections (CONTROL_EFFECT_PASSES passes: each changes D by ~1e-6 of the last).
        C: effects_deflections in controller.c."""
        return self._effects_fixed_point(
            q_meas, strains, inputs, lambda q, eps: deflections(self.Z, eps, q, self.gravity))

    def _effects_fixed_point(self, q_meas, strains, inputs, solve):
        """`solve(q_true, eps)` (a result whose [0], [1] or .D, .dth are the deflections) at the
        corrected readings eps and the true joint angles, after CONTROL_EFFECT_PASSES passes
        between it and the arm's joint map; the linear and the second-order statics share it."""
        n = self.kin.n
        tau0 = {"tau": np.zeros(n)} if self.kin.readings_need_tau else {}
        eps = self.kin.readings(q_meas, strains, **inputs, **tau0).reshape(n, 2)
        q_true = q_meas
        for _ in range(tol.CONTROL_EFFECT_PASSES):
            res = solve(q_true, eps)
            D, dth = (res.D, res.dth) if hasattr(res, "D") else res
            q_true, tau = self.kin.joints(q_meas, D, dth, **inputs)
            if self.kin.readings_need_tau:
                eps = self.kin.readings(q_meas, strains, **inputs, tau=tau).reshape(n, 2)
        return solve(q_true, eps)

    def command(self, q_meas, strains, D, dth, shift=None) -> Step:
        """The rest of a step once the deflections at q_meas are known: pose, error, and the IK's
        command. `shift` (x, y): chords shorter than the kinematics' lengths by that much (the
        second-order controller's): the pose falls short of FK by it, the command aims beyond
        the target by it. C: fa_control_command."""
        values = self._inputs()
        pose = self.kin.fk(q_meas, D, dth, **values)
        aim = self.target
        if shift is not None:
            pose[:2] -= shift
            aim = aim.copy()
            aim[:2] += shift
        err = pose_error(pose, self.target, self.kin.orientation, self.reach)
        if err <= self.tolerance:
            return Step(Status.CONVERGED, q_meas, err, pose, D, dth)
        if self.iterations >= self.max_iterations:
            return Step(Status.NO_CONVERGENCE, q_meas, err, pose, D, dth)

        def solve(v):
            if self.predictor is None:
                return self.kin.ik(aim, D, dth, self.branch, seed=q_meas, **v)
            return self.predictor.command(self, q_meas, strains, D, dth, v)
        try:
            q_new, moved = self._directed(solve, q_meas, values)
        except (Unreachable, NoConvergence):     # no command: as the C controller's ik_status
            return Step(Status.UNREACHABLE, q_meas, err, pose, D, dth)
        except NonFinite:
            return Step(Status.NONFINITE, q_meas, err, pose, D, dth)
        self.input_values.update(moved)
        self.iterations += 1
        return Step(Status.MOVE, q_new, err, pose, D, dth)

    def _directed(self, solve, q_meas, values):
        """The command, and the direction each history joint moves in to it (docs/adr/0016).

        A term in dir{j} makes the joint map depend on the side the joint comes from, which
        depends on the command: the IK is solved with the last direction, and again with the
        move's where that contradicts it (CONTROL_HISTORY_PASSES in all). Where neither side is
        consistent (the target lies within the term's band, a term whose step leads the motion)
        the command retreats beyond it by the band's width, to approach it from the side the
        last solve assumed in the next step. C: directed_ik in controller.c."""
        if not self.history:
            return solve(values), {}
        d = {k: values[k] for k, _ in self.history}
        solves = []
        for _ in range(tol.CONTROL_HISTORY_PASSES):
            q = solve({**values, **d})
            move = {k: float(np.sign(q[j] - q_meas[j])) for k, j in self.history}
            wrong = [k for k, _ in self.history if move[k] != 0 and move[k] != d[k]]
            if not wrong:
                return q, {k: move[k] if move[k] != 0 else d[k] for k, _ in self.history}
            solves.append((q, dict(d)))
            for k in wrong:
                d[k] = move[k]
        # a dead band: the last solve (directions `last`) lies against them; the one before it
        # assumed the other side, and their difference is the band
        (q, last), (other, _) = solves[-1], solves[-2]
        q_r = np.array(q, dtype=float)
        for k, j in self.history:
            if k in wrong:
                q_r[j] = q[j] - last[k] * abs(q[j] - other[j])
        moved = {k: float(np.sign(q_r[j] - q_meas[j])) for k, j in self.history}
        return q_r, {k: m if m != 0 else last[k] for k, m in moved.items()}

    def run(self, target, sense, q_start, **inputs) -> Result:
        """`inputs`: the arm's run-time inputs for the whole run (see run_loop for per-step ones)."""
        return run_loop(self, target, sense, q_start, **inputs)


def run_loop(ctrl, target, sense, q_start, **inputs) -> Result:
    """Command q_start, then step until the loop ends; `sense(q) -> (q_measured, strains)`, or
    `(q_measured, strains, {input: value})` for run-time inputs that change from step to step.
    A history input dir{j} among `inputs` is the side q_start was approached from (first step).
    `ctrl`: anything with reset/step/iterations (this Controller, or the C one via ctypes)."""
    ctrl.reset(target)
    q_cmd = np.asarray(q_start, dtype=float)
    history = []
    while True:
        sensed = sense(q_cmd)
        q_meas, strains = sensed[:2]
        now = {**inputs, **(sensed[2] if len(sensed) > 2 else {})}
        # a history input (dir{j}) given to run is where the start came from: the controller
        # keeps it from its own moves after the first step
        inputs = {k: v for k, v in inputs.items() if not history_joint(k)}
        s = ctrl.step(q_meas, strains, **now)
        history.append(s)
        if s.status != Status.MOVE:
            return Result(s.status, s.q_cmd, ctrl.iterations, s.error, s.pose, history)
        q_cmd = s.q_cmd


class Predictor:
    """Predicts the deflections at the commanded configuration (see the module docstring).

    `model`: the nominal flexarm.runtime.statics.StaticModel; `sensitivity` (n, 2, 3): gauge
    strain per (Ft, M0, c), to read the tip loads back from the strains.
    """

    def __init__(self, model, sensitivity, inner_iterations=tol.PREDICT_INNER_ITERATIONS):
        from flexarm.runtime.statics import equilibrium
        self._equilibrium = equilibrium
        self.model = model
        self.S = np.asarray(sensitivity, dtype=float)
        self.inner_iterations = int(inner_iterations)
        self.payload = None

    def estimate_payload(self, q_meas, strains, dth) -> float:
        """Least squares over every link's tip loads (Ft, M0/L), which are affine in the payload
        on a fixed geometry; Newton steps absorb the geometry's small dependence on it."""
        phi = cv.root_angles(q_meas, dth)
        c = cv.transverse_share(self.model.gravity, phi)
        m = np.array([np.linalg.solve(self.S[i, :, :2], strains[i] - self.S[i, :, 2] * c[i])
                      for i in range(len(c))])
        w = np.stack([np.ones(self.model.n), 1.0 / self.model.lengths], axis=-1)
        P = 0.0
        for _ in range(tol.PREDICT_PAYLOAD_STEPS):
            eq = self._equilibrium(self.model, np.stack([q_meas, q_meas]), np.array([P, P + 1.0]))
            a = ((eq.loads[1, :, :2] - eq.loads[0, :, :2]) * w).ravel()
            r = ((m - eq.loads[0, :, :2]) * w).ravel()
            if not a @ a > 0:          # no weight loads a link (gravity: none): no payload to read
                break
            P += float(a @ r / (a @ a))
        return P

    def command(self, ctrl: Controller, q_meas, strains, D, dth, inputs=None):
        P = self.estimate_payload(q_meas, strains, dth)
        self.payload = P
        here = self._equilibrium(self.model, q_meas, P)
        inputs = ctrl._inputs() if inputs is None else inputs
        q = ctrl.kin.ik(ctrl.target, D, dth, ctrl.branch, seed=q_meas, **inputs)
        for _ in range(self.inner_iterations):
            there = self._equilibrium(self.model, q, P)
            Dp = D + there.D - here.D
            Tp = dth + there.dth - here.dth
            q_next = ctrl.kin.ik(ctrl.target, Dp, Tp, ctrl.branch, seed=q, **inputs)
            done = np.max(np.abs(q_next - q)) <= tol.PREDICT_INNER_TOLERANCE
            q = q_next
            if done:
                break
        return q
