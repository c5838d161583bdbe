"""Build the C controller with an arm's generated C and drive it from Python (ctypes).

For tests and benchmarks on the host: `build(name, out_dir)` compiles runtime/c/controller.c with
generated/<name>/<name>.c into a shared library; `CController` has the same `reset`, `step` and
`run` as flexarm.runtime.controller.Controller, so the two can be driven with the same strains.
"""
from __future__ import annotations

import ctypes
import pathlib
import shutil
import subprocess

import numpy as np

from flexarm.names import identifier
from flexarm.vocabulary import history_joint
from flexarm.runtime.controller import Result, Status, Step, run_loop
from flexarm.runtime.kinematics import NonFinite, Unreachable

HERE = pathlib.Path(__file__).resolve().parent
C_DIR = HERE / "c"
GENERATED = HERE.parent / "generated"
MAX_LINKS = 6
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC", "-shared")

_REAL = ctypes.c_double
_P = ctypes.POINTER(_REAL)
FK = ctypes.CFUNCTYPE(ctypes.c_int, _P, _P, _P, _P)
IK = ctypes.CFUNCTYPE(ctypes.c_int, _P, _P, _P, ctypes.c_int, _P)
# an arm derived with effects (docs/adr/0014): the run-time inputs in[] after T
FKX = ctypes.CFUNCTYPE(ctypes.c_int, _P, _P, _P, _P, _P)
IKX = ctypes.CFUNCTYPE(ctypes.c_int, _P, _P, _P, _P, ctypes.c_int, _P)
READINGS = ctypes.CFUNCTYPE(ctypes.c_int, _P, _P, _P, _P, _P)
JOINTS = ctypes.CFUNCTYPE(ctypes.c_int, _P, _P, _P, _P, _P, _P)
MAX_INPUTS = 8


class _Fx(ctypes.Structure):
    _fields_ = [("fk", FKX), ("ik", IKX), ("readings", READINGS), ("joints", JOINTS)]

_SIZEOF = """#include <stddef.h>
#include "controller.h"
#include "second_order.h"
size_t fa_sizeof_controller(void) { return sizeof(fa_controller); }
size_t fa_sizeof_so_controller(void) { return sizeof(fa_so_controller); }
"""


class _Ctl(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("Z", (_REAL * 6) * MAX_LINKS), ("gravity", _REAL * 2),
                ("branch", ctypes.c_int), ("orientation", ctypes.c_int), ("reach", _REAL), ("tolerance", _REAL),
                ("max_iterations", ctypes.c_int), ("fk", FK), ("ik", IK), ("fx", _Fx),
                ("n_inputs", ctypes.c_int), ("inputs", _REAL * MAX_INPUTS),
                ("history", ctypes.c_int * MAX_LINKS), ("target", _REAL * 3),
                ("iterations", ctypes.c_int), ("error", _REAL), ("D", _REAL * MAX_LINKS),
                ("T", _REAL * MAX_LINKS), ("pose", _REAL * 3)]


SO_MAX_NODES = 60           # second_order.h FA_SO_MAX_NODES


class _SoModel(ctypes.Structure):
    _fields_ = [("nodes", ctypes.c_int)] + [(k, _P) for k in
                                            ("Q", "tail_G", "beyond", "flexibility", "s", "gauge", "length")]


class _SoCtl(ctypes.Structure):
    _fields_ = [("base", _Ctl), ("model", _SoModel), ("beyond_tip", _REAL * MAX_LINKS),
                ("payload_start", _REAL), ("shortening", _REAL * MAX_LINKS), ("phi", _REAL * MAX_LINKS),
                ("payload", _REAL), ("passes", ctypes.c_int),
                ("x", (_REAL * SO_MAX_NODES) * MAX_LINKS), ("y", (_REAL * SO_MAX_NODES) * MAX_LINKS),
                ("work", (_REAL * SO_MAX_NODES) * 4)]


def build(name: str, out_dir, cc: str | None = None) -> pathlib.Path:
    """Compile the controller and an arm's generated C into out_dir/lib<name>_ctl.so. `name` is
    a folder `flexarm derive` wrote (generated/my_arm) or the name of one in flexarm.generated."""
    gen = pathlib.Path(name)
    if not (gen / f"{gen.name}.c").is_file():
        gen = GENERATED / str(name)
    name = gen.name
    cc = cc or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise FileNotFoundError("no C compiler (cc/gcc) on PATH")
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    glue = out_dir / "fa_sizeof.c"
    glue.write_text(_SIZEOF)
    lib = out_dir / f"lib{name}_ctl.so"
    cmd = [cc, *CFLAGS, f"-I{C_DIR}", f"-I{gen}", str(C_DIR / "controller.c"), str(C_DIR / "second_order.c"),
           str(gen / f"{name}.c"), str(glue), "-o", str(lib), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return lib


def _arr(v, n):
    a = np.ascontiguousarray(np.asarray(v, dtype=float).ravel())
    if a.size != n:
        raise ValueError(f"expected {n} numbers, got {a.size}")
    return a, a.ctypes.data_as(_P)


def _effects_fns(fn) -> _Fx:
    """The generated functions of an arm with effects (fn(kind, suffix): a library symbol)."""
    return _Fx(fn(FKX, "fk"), fn(IKX, "ik"), fn(READINGS, "readings"), fn(JOINTS, "joints"))


def _inputs_start(inputs, values):
    """The run-time inputs' starting values as a C array (one spare entry: never empty)."""
    start = [float((values or {}).get(k, 0.0)) for k in inputs]
    return _arr(start + [0.0], len(start) + 1)


class CController:
    """reach, tolerance: as Controller's (the generated params' `reach` and `tolerance`).
    `inputs`: an arm derived with effects: its run-time input names in order (the generated
    kinematics' INPUTS) and `input_values` their starting values (payload: the arm file's);
    step/run take new values as keywords, as Controller does."""

    def __init__(self, lib_path, name: str, n: int, Z, gravity, branch=-1, *, reach, tolerance,
                 max_iterations=50, inputs=(), input_values=None):
        self.lib = ctypes.CDLL(str(lib_path))
        self.lib.fa_sizeof_controller.restype = ctypes.c_size_t
        if self.lib.fa_sizeof_controller() != ctypes.sizeof(_Ctl):
            raise RuntimeError("fa_controller layout differs from the ctypes mirror in cbinding.py")
        for f in ("fa_control_init", "fa_control_init_effects", "fa_control_step", "fa_rigid_command",
                  "fa_control_history"):
            getattr(self.lib, f).restype = ctypes.c_int
        self.n = n
        self.ctl = _Ctl()
        ident = identifier(name)
        fn = lambda kind, suffix: kind(ctypes.cast(getattr(self.lib, f"{ident}_{suffix}"), ctypes.c_void_p).value)
        z, zp = _arr(Z, 6 * n)
        g, gp = _arr(gravity, 2)
        self.inputs = tuple(inputs)
        self.effects = hasattr(self.lib, f"{ident}_readings")
        if self.effects:
            self._fx, (iv, ip) = _effects_fns(fn), _inputs_start(self.inputs, input_values)
            st = self.lib.fa_control_init_effects(ctypes.byref(self.ctl), n, zp, gp, ctypes.byref(self._fx),
                                                  len(self.inputs), ip, int(branch), _REAL(reach),
                                                  _REAL(tolerance), int(max_iterations))
        else:
            self._fk, self._ik = fn(FK, "fk"), fn(IK, "ik")
            st = self.lib.fa_control_init(ctypes.byref(self.ctl), n, zp, gp, self._fk, self._ik,
                                          int(branch), _REAL(reach), _REAL(tolerance), int(max_iterations))
        if st != 0:
            raise ValueError(f"fa_control_init: status {st}")
        # history inputs dir{j} (docs/adr/0016): the C controller keeps them from its own moves
        at = {history_joint(k): i for i, k in enumerate(self.inputs) if history_joint(k)}
        if at:
            index = (ctypes.c_int * n)(*(at.get(j, -1) for j in range(1, n + 1)))
            st = self.lib.fa_control_history(ctypes.byref(self.ctl), index)
            if st != 0:
                raise ValueError(f"fa_control_history: status {st}")

    @property
    def iterations(self) -> int:
        return int(self.ctl.iterations)

    def reset(self, target):
        t = np.zeros(3)
        t[:len(target)] = target
        tt, tp = _arr(t, 3)
        self.lib.fa_control_reset(ctypes.byref(self.ctl), tp)

    def rigid_command(self, target, **inputs) -> np.ndarray:
        """As Controller.rigid_command: the rigid IK of `target` (sets it as the target), at the
        run-time inputs given (an arm with effects) or set last."""
        self.set_inputs(**inputs)
        self.reset(target)
        q = np.zeros(self.n)
        st = Status(self.lib.fa_rigid_command(ctypes.byref(self.ctl), q.ctypes.data_as(_P)))
        if st == Status.NONFINITE:
            raise NonFinite("fa_rigid_command: non-finite target")
        if st != Status.CONVERGED:
            raise Unreachable("fa_rigid_command: target outside the workspace")
        return q

    def set_inputs(self, **values):
        for k, v in values.items():
            if k not in self.inputs:
                raise ValueError(f"arm inputs are {self.inputs or '(none)'}; not {k}")
            self.ctl.inputs[self.inputs.index(k)] = float(v)

    def step(self, q_meas, strains, **inputs) -> Step:
        self.set_inputs(**inputs)
        qm, qp = _arr(q_meas, self.n)
        s, sp = _arr(strains, 2 * self.n)
        q = np.zeros(self.n)
        st = Status(self.lib.fa_control_step(ctypes.byref(self.ctl), qp, sp, q.ctypes.data_as(_P)))
        return Step(st, q, float(self.ctl.error), np.array(self.ctl.pose[:]),
                    np.array(self.ctl.D[:self.n]), np.array(self.ctl.T[:self.n]))

    def run(self, target, sense, q_start, **inputs) -> Result:
        return run_loop(self, target, sense, q_start, **inputs)


class CSecondOrderController(CController):
    """runtime/c/second_order.c behind the interface of flexarm.runtime.second_order's
    SecondOrderController, its numbers from the arm's params (SECOND_ORDER)."""

    def __init__(self, lib_path, name: str, params, branch=-1, tolerance=None, max_iterations=50,
                 inputs=(), input_values=None):
        """tolerance: the params' (relative to the reach, or the arm file's) unless given.
        inputs, input_values: an arm derived with effects, as CController's."""
        from flexarm.runtime.second_order import LinkStatics
        self.lib = ctypes.CDLL(str(lib_path))
        self.lib.fa_sizeof_so_controller.restype = ctypes.c_size_t
        if self.lib.fa_sizeof_so_controller() != ctypes.sizeof(_SoCtl):
            raise RuntimeError("fa_so_controller layout differs from the ctypes mirror in cbinding.py")
        for f in ("fa_so_control_init", "fa_so_control_init_effects", "fa_so_control_step", "fa_rigid_command"):
            getattr(self.lib, f).restype = ctypes.c_int
        links = LinkStatics.from_params(params)      # checks that the arm has them
        self.n = n = links.n
        self.so = _SoCtl()
        self.ctl = self.so.base        # a view into so: CController's reset and rigid command act on it
        ident = identifier(name)
        fn = lambda kind, suffix: kind(ctypes.cast(getattr(self.lib, f"{ident}_{suffix}"), ctypes.c_void_p).value)
        self.inputs = tuple(inputs)
        self.effects = hasattr(self.lib, f"{ident}_readings")
        # the model points into these arrays: kept alive with the controller
        self._arrays = {k: _arr(getattr(links, k), getattr(links, k).size) for k in
                        ("Q", "tail_G", "beyond", "flexibility", "s", "gauge", "length")}
        model = _SoModel(links.Q.shape[-1], *(self._arrays[k][1] for k in
                                             ("Q", "tail_G", "beyond", "flexibility", "s", "gauge", "length")))
        w, wp = _arr(params.weight, n)
        t, tp = _arr(params.tip_weight, n)
        g, gp = _arr(params.gravity, 2)
        self._keep = (w, t, g)
        tolerance = _REAL(params.tolerance if tolerance is None else tolerance)
        if self.effects:
            self._fx, (iv, ip) = _effects_fns(fn), _inputs_start(self.inputs, input_values)
            st = self.lib.fa_so_control_init_effects(ctypes.byref(self.so), n, ctypes.byref(model), wp, tp,
                                                     _REAL(params.payload), gp, ctypes.byref(self._fx),
                                                     len(self.inputs), ip, int(branch), _REAL(params.reach),
                                                     tolerance, int(max_iterations))
        else:
            self._fk, self._ik = fn(FK, "fk"), fn(IK, "ik")
            st = self.lib.fa_so_control_init(ctypes.byref(self.so), n, ctypes.byref(model), wp, tp,
                                             _REAL(params.payload), gp, self._fk, self._ik, int(branch),
                                             _REAL(params.reach), tolerance, int(max_iterations))
        if st != 0:
            raise ValueError(f"fa_so_control_init: status {st}")

    def step(self, q_meas, strains, **inputs) -> Step:
        self.set_inputs(**inputs)
        qm, qp = _arr(q_meas, self.n)
        s, sp = _arr(strains, 2 * self.n)
        q = np.zeros(self.n)
        st = Status(self.lib.fa_so_control_step(ctypes.byref(self.so), qp, sp, q.ctypes.data_as(_P)))
        b = self.so.base
        return Step(st, q, float(b.error), np.array(b.pose[:]), np.array(b.D[:self.n]), np.array(b.T[:self.n]))

    @property
    def shortening(self) -> np.ndarray:
        return np.array(self.so.shortening[:self.n])

    @property
    def payload(self) -> float:
        return float(self.so.payload)
