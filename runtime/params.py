"""An arm's numbers for the runtime: generated/<name>/params.py (the Python twin of
<name>_constants.h), read without sympy, casadi or the derivation.

The route from an arm file to Z is one: flexarm.derive.codegen.arm_params (beam derivation) ->
the backends print that dict into params.py and the constants header -> `load(name)` here (or
`from_dict` on the same dict, for an arm that has not been derived).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm import tolerances as tol
from flexarm.errors import InputError
from flexarm.runtime.statics import StaticModel


@dataclass(frozen=True)
class Params:
    """Fields of the constants header, as arrays with one leading entry per link."""
    name: str
    arm_sha256: str
    length: np.ndarray           # (n,)
    Z: np.ndarray                # (n, 6)
    has_Z: np.ndarray            # (n,) bool
    compliance: np.ndarray       # (n, 2, 3) rows (D, dth), columns (Ft, M0, c)
    has_compliance: np.ndarray
    sensitivity: np.ndarray      # (n, 2, 3) rows (eps1, eps2)
    has_sensitivity: np.ndarray
    n_gauges: np.ndarray         # (n,) int
    gauge_at: np.ndarray         # (n, 2)
    gauge_offset: np.ndarray     # (n, 2)
    weight: np.ndarray           # (n,) own total weight
    moment: np.ndarray           # (n,) its first moment about the root
    c33: np.ndarray              # (n,) integral W^2 / EI dl
    tip_weight: np.ndarray       # (n,)
    gravity: np.ndarray          # (2,) the true gravity (an arm file's gravity_tilt applied); (0, 0) for an arm in a horizontal plane (`gravity: none`)
    payload: float
    reach: float                 # sum of the link lengths: the scale of every length tolerance
    tolerance: float             # the compensation loop's pose tolerance (arm file `controller:`, else relative)
    statics: str = "linear"      # the arm file's: which controller from_generated builds
    second_order: dict = None    # SECOND_ORDER of params.py: the link statics of the second-order
                                 # controller (flexarm.derive.link_statics); None before they existed
    # The arm file's effects as derived (flexarm.derive.effects): {"carried": [...], "left_out":
    # [{..., "reason"}], "inputs": [...]}; {} for a nominal arm.
    effects: dict = None

    @property
    def n(self) -> int:
        return len(self.length)

    @classmethod
    def from_dict(cls, d: dict, name: str = "", arm_sha256: str = "", effects: dict | None = None) -> "Params":
        flags = ("has_Z", "has_compliance", "has_sensitivity")
        plain = ("name", "arm_sha256", "payload", "statics", "second_order", "reach", "tolerance", "effects")
        arrays = {k: np.array(d[k], dtype=bool if k in flags else int if k == "n_gauges" else float)
                  for k in cls.__dataclass_fields__ if k not in plain}
        # a folder derived before reach and tolerance were written: the defaults of arm_params
        reach = float(d.get("reach", np.sum(arrays["length"])))
        return cls(name=name, arm_sha256=arm_sha256, payload=float(d["payload"]), reach=reach,
                   tolerance=float(d.get("tolerance", tol.POSE_TOLERANCE_REL * reach)),
                   statics=str(d.get("statics", "linear")), second_order=d.get("second_order"),
                   effects=dict(effects or {}), **arrays)

    @classmethod
    def from_module(cls, module) -> "Params":
        d = dict(module.PARAMS, statics=getattr(module, "STATICS", "linear"),
                 second_order=getattr(module, "SECOND_ORDER", None))
        return cls.from_dict(d, module.NAME, module.ARM_SHA256, getattr(module, "EFFECTS", {}))

    def require_Z(self):
        """Z of every link, or an error naming the first link without them."""
        missing = np.flatnonzero(~self.has_Z)
        if missing.size:
            raise InputError(f"arm {self.name}: link {missing[0] + 1} has no Z constants "
                             f"(neither gauges with EI nor identified Z in the arm file)")
        return self.Z

    def static_model(self) -> StaticModel:
        """The nominal statics (what the predictive controller assumes); needs every EI."""
        missing = np.flatnonzero(~self.has_compliance)
        if missing.size:
            raise InputError(f"arm {self.name}: link {missing[0] + 1} has no compliance (no EI "
                             f"in the arm file): the predictive controller needs the statics")
        C = self.compliance
        return StaticModel(lengths=self.length.copy(), gravity=self.gravity.copy(), compliance=C,
                           cw=np.stack([C[:, 0, 2], C[:, 1, 2], self.c33], axis=-1),
                           weight=self.weight, moment=self.moment, tip_weight=self.tip_weight)


def load(path_or_name, arm_sha256: str | None = None) -> Params:
    """generated/<name>/params.py, from wherever `flexarm derive` wrote it (as
    flexarm.runtime.kinematics.load: a folder, or a name; see flexarm.runtime.locate)."""
    from flexarm.runtime import locate
    return Params.from_module(locate.import_part(path_or_name, "params", arm_sha256))
