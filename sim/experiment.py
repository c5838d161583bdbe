"""The runtime controller driven by the plant: point-to-point and path mode (thesis ch. V, VI).

'Rigid' = the rigid-body IK command (zero deflections) applied to the flexible plant;
'compensated' = the Fig. 13 loop from there, on the plant's strains. Poses reported are what
the plant really reaches, not what the controller believes.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexarm.conventions import history_directions
from flexarm.runtime import controller as rc
from flexarm.runtime import kinematics as rk
from flexarm.runtime import params as rp
from flexarm.runtime import trajectory
from flexarm.sim.plant import Plant
from flexarm.vocabulary import history_joint


def kinematics_for(arm) -> rk.Kinematics:
    """generated/<arm.name>; else a generated arm with the same lengths (kinematics depend on
    nothing else, e.g. arms/feng2_sim.yaml runs on generated/feng2). Looked up as
    `flexarm.runtime.kinematics.load` does: ./generated/ first, then the shipped ones. A folder
    of ./generated/ counts only if derived from this very arm file (flexarm.runtime.locate
    checks its manifest before importing anything); any kinematics only with the arm's lengths."""
    from flexarm.derive import codegen
    sha = codegen.arm_file_sha256(arm)
    lengths = tuple(float(v) for v in arm.lengths)
    import pkgutil
    import flexarm.generated as shipped
    # the shipped ones by their folder (a name would find ./generated/<name> first again)
    installed = [Path(i.module_finder.path) / i.name for i in pkgutil.iter_modules(shipped.__path__)]
    local = [w for w in rk.derived().values() if not isinstance(w, str)]
    for where in (arm.name, *local, *installed):
        try:
            kin = rk.load(where, arm_sha256=sha)
        except ModuleNotFoundError:
            continue
        if kin.lengths == lengths:
            return kin
    raise ModuleNotFoundError(f"no generated kinematics for arm {arm.name!r} (lengths {arm.lengths}); "
                              f"run `flexarm derive {arm.path or arm.name}`")


def params_for(arm) -> rp.Params:
    """The controller's numbers for an arm file: generated/<arm.name>/params.py when it was
    derived from this very file (its ARM_SHA256); else (not derived, or edited since) the same
    numbers made in memory by what writes params.py (flexarm.derive.codegen.arm_params): one
    computation of Z either way, never a second one here."""
    from flexarm.derive import codegen
    sha = codegen.arm_file_sha256(arm)
    try:
        p = rp.load(arm.name, arm_sha256=sha)
        if p.arm_sha256 == sha:
            return p
    except ModuleNotFoundError:
        pass
    return rp.Params.from_dict(codegen.arm_params(arm), arm.name, sha)


@dataclass
class Setup:
    arm: object
    plant: Plant
    kin: rk.Kinematics
    params: rp.Params                # what the controller knows of the arm (Z, nominal statics)
    branch: int = -1
    # An arm file with effects or terms: the folder of its own derivation, where the controller's
    # kinematics and numbers come from (flexarm.sim.derived); None: as the arm's lengths find them.
    folder: object = None
    inputs: dict = field(default_factory=dict)   # run-time values of the recording columns (temperature)
    # an arm whose terms use dir{j} (docs/adr/0016): where the arm is and the side each joint came
    # from (the commands' history: it starts at zero, no history)
    arm_state: dict = field(default_factory=dict)

    @classmethod
    def of(cls, arm, plant=None, branch=-1, inputs=None):
        plant = plant or Plant(arm)
        if arm.effects or arm.terms:
            from flexarm.sim.derived import for_arm
            folder = for_arm(arm)
            return cls(arm, plant, rk.load(folder), rp.load(folder), int(branch), folder, dict(inputs or {}))
        return cls(arm, plant, kinematics_for(arm), params_for(arm), int(branch), None, dict(inputs or {}))

    @property
    def Z(self) -> np.ndarray:
        return self.params.require_Z()

    def controller(self, predictive=False, **kw) -> rc.Controller:
        """As `Controller.from_generated` builds it: from the arm's own derived folder when it has
        effects, else from params_for's numbers (the same as generated/<name>/params.py); for the
        arm's statics (a `--statics` of the command included): `second-order` gives the
        second-order controller (flexarm.runtime.second_order)."""
        kw.setdefault("statics", self.arm.statics)
        if self.folder is not None:
            return rc.Controller.from_generated(self.folder, predictive, branch=self.branch, **kw)
        return rc.Controller.from_params(self.kin, self.params, predictive, branch=self.branch, **kw)

    def not_modelled(self) -> list[str]:
        """The arm file's effects and terms the controller does not carry, with the reason (the
        compensated error shows them): what derive recorded as left out."""
        if not (self.arm.effects or self.arm.terms):
            return []
        effects = getattr(self.params, "effects", None)
        if effects is None:
            return ["every effect and term of the arm file (this derivation carries none into the controller)"]
        return [_left_out_text(e) for e in effects.get("left_out", ())]

    def variables(self):
        """What the plant's terms read besides q, tau and payload (None: nothing given). A term on
        the recording order sees `sample` 1 (as the plant's single pose does), batch or not."""
        out = dict(self.inputs)
        if any("sample" in t.variables for t in self.arm.terms):
            out.setdefault("sample", 1.0)
        return out or None

    @property
    def has_history(self) -> bool:
        return any(t.history for t in self.arm.terms)

    def directions(self, q=None) -> dict:
        """dir{j} of the arm now, or after a move to `q` (the state is not changed)."""
        n = len(self.arm.links)
        last = self.arm_state.get("q", np.zeros(n))
        d = self.arm_state.get("dir", np.zeros(n))
        if q is not None:
            d = history_directions(np.stack([last, np.asarray(q, dtype=float)]), initial=d)[1]
        return {f"dir{j + 1}": float(d[j]) for j in range(n)}

    def move(self, q):
        d = self.directions(q)
        self.arm_state = {"q": np.asarray(q, dtype=float).copy(), "dir": np.array(list(d.values()))}

    def controller_inputs(self, ctrl, payload) -> dict:
        """The run-time inputs `ctrl` asks for (Controller.inputs): the payload it carries and the
        values of the recording columns (a history input dir{j}: the controller keeps it)."""
        out = {}
        for k in getattr(ctrl, "inputs", ()):
            if history_joint(k):
                continue
            if k == "payload":
                out[k] = float(payload)
            elif k in self.inputs:
                out[k] = float(self.inputs[k])
            else:
                from flexarm.errors import InputError
                raise InputError(f"{self.arm.path or self.arm.name}: the controller needs a value of {k!r} "
                                 f"(--input {k}=VALUE)")
        return out

    def sense(self, payload):
        variables = self.variables()

        def read(q):
            if self.has_history:
                self.move(q)
                st = self.plant.solve(q, payload, {**(variables or {}), **self.directions()})
            else:
                st = self.plant.solve(q, payload, variables)
            return np.asarray(q, dtype=float), st.strains
        return read


def _left_out_text(e) -> str:
    if isinstance(e, str):
        return e
    where = ", ".join(f"{k} {e[k]}" for k in ("joint", "link", "gauge") if e.get(k))
    what = e.get("expression") or e.get("value")
    return (f"{e.get('effect', '?')}{' at ' + where if where else ''}"
            + (f" ({e['quantity']} + {what})" if e.get("quantity") else f" = {what}" if what is not None else "")
            + (f": {e['reason']}" if e.get("reason") else ""))


@dataclass
class PointResult:
    target: np.ndarray
    rigid_q: np.ndarray
    rigid_pose: np.ndarray
    status: rc.Status
    q: np.ndarray
    pose: np.ndarray
    iterations: int
    error: float                     # pose_error (eq. 5.1, unit-free) of the pose the plant really reached
    history: list = field(default_factory=list)
    reach: float = float("nan")      # the arm's: the scale of `error` and of the orientation in it

    @property
    def rigid_error(self) -> float:
        """pose_error of the pose the rigid command reaches."""
        return rc.pose_error(self.rigid_pose, self.target, len(self.q) >= 3, self.reach)

    def as_dict(self):
        deg = np.degrees
        return {
            "target": [float(self.target[0]), float(self.target[1]), float(deg(self.target[2]))],
            "rigid": {"x": float(self.rigid_pose[0]), "y": float(self.rigid_pose[1]),
                      "phi_deg": float(deg(self.rigid_pose[2])), "q_deg": deg(self.rigid_q).tolist()},
            "compensated": {"x": float(self.pose[0]), "y": float(self.pose[1]),
                            "phi_deg": float(deg(self.pose[2])), "q_deg": deg(self.q).tolist(),
                            "iterations": int(self.iterations), "status": self.status.name.lower(),
                            "error": float(self.error)},
        }


def point_to_point(setup: Setup, target, payload=None, predictive=False, controller=None, **kw) -> PointResult:
    """Rigid-body command first, then the compensation loop from there (thesis V.3).
    `controller`: another controller with the same interface (e.g. the C one via cbinding)."""
    payload = setup.arm.payload if payload is None else payload
    target = np.array(target, dtype=float)
    if target.shape == (2,):
        target = np.append(target, 0.0)
    ctrl = controller or setup.controller(predictive, **kw)
    given = setup.controller_inputs(ctrl, payload)
    if given:
        ctrl.set_inputs(**given)
    q_rigid = ctrl.rigid_command(target)
    variables = setup.variables()
    if setup.has_history:       # the side of the move to the rigid command, which the controller made
        side = setup.directions(q_rigid)
        given.update({k: side[k] for k in getattr(ctrl, "inputs", ()) if history_joint(k)})
        variables = {**(variables or {}), **side}
    rigid = setup.plant.solve(q_rigid, payload, variables)
    res = ctrl.run(target, setup.sense(payload), q_rigid, **given)
    if setup.has_history:
        variables = {**(variables or {}), **setup.directions()}
    final = setup.plant.solve(res.q, payload, variables)
    err = rc.pose_error(final.pose, target, setup.kin.orientation, sum(setup.kin.lengths))
    return PointResult(target, q_rigid, rigid.pose, res.status, res.q, final.pose,
                       res.iterations, err, res.history, sum(setup.kin.lengths))


@dataclass
class PathResult:
    t: np.ndarray
    targets: np.ndarray              # (m, 3)
    rigid_arm: np.ndarray            # a rigid arm under the rigid command: on the line
    flexible: np.ndarray             # the flexible plant under the rigid command
    compensated: np.ndarray          # the flexible plant under the compensation loop
    iterations: np.ndarray           # commands per path point
    status: list


def path(setup: Setup, start, end, duration, steps, payload=None, predictive=False,
         controller=None, tolerance=None) -> PathResult:
    """Straight line at uniform speed, compensated at every path point (Fig. 16). The loop at
    point k starts from the configuration reached at point k-1: the current deflections stand in
    for those at the next point."""
    payload = setup.arm.payload if payload is None else payload
    t, targets = trajectory.straight_line(start, end, duration, steps)
    ctrl = controller or setup.controller(predictive, **({} if tolerance is None else {"tolerance": tolerance}))
    given = setup.controller_inputs(ctrl, payload)
    if given:
        ctrl.set_inputs(**given)
    q_rigid = np.array([ctrl.rigid_command(p) for p in targets])
    rigid_arm = setup.kin.fk(q_rigid, np.zeros_like(q_rigid), np.zeros_like(q_rigid), **given)
    variables = setup.variables()
    flexible = setup.plant.solve(q_rigid, payload, variables).pose
    sense = setup.sense(payload)
    comp, its, status = [], [], []
    q = q_rigid[0]
    for p in targets:
        res = ctrl.run(p, sense, q, **given)
        q = res.q
        comp.append(setup.plant.solve(q, payload, variables).pose)
        its.append(res.iterations)
        status.append(res.status)
    return PathResult(t, targets, rigid_arm, flexible, np.array(comp), np.array(its), status)


def joint_motion(commands, speed, rate):
    """Cubic joint moves (eqs. 6.5-6.10) through successive commands, as the two-link experiment
    drives its joints: each move's planned time T is the largest joint change over the average
    speed (rad/s), sampled at `rate` Hz. Returns times (m,) and joint angles (m, n)."""
    commands = np.asarray(commands, dtype=float)
    times, qs, t0 = [0.0], [commands[0]], 0.0
    for a, b in zip(commands[:-1], commands[1:]):
        T = max(float(np.max(np.abs(b - a))) / speed, 1.0 / rate)
        t = np.arange(1, int(np.ceil(T * rate)) + 1) / rate
        pos, _, _ = trajectory.cubic(a, b, T, t)
        times.extend(t0 + np.minimum(t, T))
        qs.extend(pos)
        t0 += T
    return np.array(times), np.array(qs)
