"""generated/<name>/params.py: against the C compiler's reading of <name>_constants.h, against
the closed forms of a uniform link, and the runtime built from it alone (sys.modules)."""
from __future__ import annotations

import importlib
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest

from flexarm.derive.armfile import load_arm, loads_arm
from flexarm.runtime import params as rp
from flexarm.runtime.controller import Controller, Status
from tests.support import COMMITTED, REPO

GCC = shutil.which("gcc")
# field -> the C type of one entry (the struct's order is the header's)
FIELDS = {"length": "r", "Z": "r", "has_Z": "i", "compliance": "r", "has_compliance": "i",
          "sensitivity": "r", "has_sensitivity": "i", "n_gauges": "i", "gauge_at": "r",
          "gauge_offset": "r", "weight": "r", "moment": "r", "c33": "r", "tip_weight": "r",
          "gravity": "r", "payload": "r", "reach": "r", "tolerance": "r"}
SCALARS = ("payload", "reach", "tolerance")


def _header_values(name: str, tmp_path, precision: str) -> dict:
    """Every field of <NAME>_PARAMS[_F]_DEFAULTS as the C compiler reads it (%.17g)."""
    suffix, struct = ("", f"{name}_params") if precision == "double" else ("_F", f"{name}_params_f")
    lines = [f'#include <stdio.h>\n#include "{name}_constants.h"\n',
             f"int main(void) {{ static const {struct} p = {name.upper()}_PARAMS{suffix}_DEFAULTS;",
             "  const int *k; size_t j;" + ("  const double *d;" if precision == "double" else "")]
    for f, kind in FIELDS.items():
        if f in SCALARS:
            lines.append(f'  printf("{f} %.17g\\n", (double)p.{f});')
        elif kind == "i":
            lines.append(f'  printf("{f}"); k = (const int *)&p.{f};'
                         f'  for (j = 0; j < sizeof p.{f} / sizeof(int); ++j) printf(" %d", k[j]);'
                         f'  printf("\\n");')
        elif precision == "double":
            lines.append(f'  printf("{f}"); d = (const double *)&p.{f};'
                         f'  for (j = 0; j < sizeof p.{f} / sizeof(double); ++j) printf(" %.17g", d[j]);'
                         f'  printf("\\n");')
        else:
            lines.append(f'  printf("{f}"); {{ const float *x = (const float *)&p.{f};'
                         f'  for (j = 0; j < sizeof p.{f} / sizeof(float); ++j) printf(" %.9g", (double)x[j]); }}'
                         f'  printf("\\n");')
    lines.append("  return 0; }\n")
    src, exe = tmp_path / f"dump_{name}_{precision}.c", tmp_path / f"dump_{name}_{precision}"
    src.write_text("\n".join(lines))
    subprocess.run([GCC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-I", str(REPO / "generated" / name), str(src), "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return {ln.split()[0]: [float(v) for v in ln.split()[1:]] for ln in out.splitlines()}


@pytest.mark.skipif(GCC is None, reason="gcc not installed")
@pytest.mark.parametrize("name", COMMITTED)
def test_params_py_is_the_constants_header(name, tmp_path):
    """Field by field, bit for bit (double); the float struct holds the nearest floats."""
    mod = importlib.import_module(f"flexarm.generated.{name}.params")
    assert set(mod.PARAMS) == set(FIELDS)
    c = _header_values(name, tmp_path, "double")
    cf = _header_values(name, tmp_path, "float")
    for f in FIELDS:
        py = np.ravel(np.asarray(mod.PARAMS[f], dtype=float))
        assert py.tolist() == c[f], f
        assert np.array_equal(np.float32(py), np.float32(cf[f])), f
    assert mod.N_LINKS == len(mod.PARAMS["length"]) == len(c["length"])


def test_params_against_closed_forms_of_a_uniform_link():
    """arms/feng3.yaml: uniform rods, so with W(l) = G l^2 / 2 (l from the free end)
    C = [[L^3/3, L^2/2, G L^4/8], [L^2/2, L, G L^3/6]] / EI, C33 = G^2 L^5 / (20 EI),
    weight G L, moment G L^2 / 2, strains U/EI (Ft H + M0 + c G H^2/2); and Z turns the strains
    of any loads into the deflections the compliance gives."""
    p = rp.load("feng3")
    arm = load_arm(REPO / "arms" / "feng3.yaml")
    assert p.arm_sha256 and p.arm_sha256 != "0" * 64
    EI = 10e6 * math.pi * 0.5 ** 4 / 4
    G = 0.0975 * math.pi * 0.5 ** 2
    rng = np.random.default_rng(3)
    for i, link in enumerate(arm.links):
        L = link.length
        C = np.array([[L ** 3 / 3, L ** 2 / 2, G * L ** 4 / 8], [L ** 2 / 2, L, G * L ** 3 / 6]]) / EI
        S = np.array([[g.offset / EI * v for v in (g.at, 1.0, G * g.at ** 2 / 2)] for g in link.gauges])
        np.testing.assert_allclose(p.compliance[i], C, rtol=1e-12)
        np.testing.assert_allclose(p.sensitivity[i], S, rtol=1e-12)
        assert p.c33[i] == pytest.approx(G ** 2 * L ** 5 / (20 * EI), rel=1e-12)
        assert p.weight[i] == pytest.approx(G * L, rel=1e-12)
        assert p.moment[i] == pytest.approx(G * L ** 2 / 2, rel=1e-12)
        for _ in range(5):
            loads = rng.normal(size=3)
            eps = S @ loads
            Z = p.Z[i]
            pred = [Z[0] * eps[0] + Z[1] * eps[1] + Z[2] * loads[2],
                    Z[3] * eps[0] + Z[4] * eps[1] + Z[5] * loads[2]]
            np.testing.assert_allclose(pred, C @ loads, rtol=1e-9, atol=1e-15)
    assert p.gravity.tolist() == list(arm.gravity) and p.payload == arm.payload
    assert p.has_Z.all() and p.has_compliance.all() and p.has_sensitivity.all()


def test_identified_arm_has_z_but_no_statics():
    p = rp.load("feng2")
    arm = load_arm(REPO / "arms" / "feng2.yaml")
    assert p.Z.tolist() == [list(k.Z) for k in arm.links]
    assert not p.has_compliance.any()
    with pytest.raises(ValueError, match="link 1 has no compliance"):
        p.static_model()
    assert Controller.from_params(_kin("feng2"), p).Z.tolist() == p.Z.tolist()   # Fig. 13 needs Z only


def _kin(name):
    from flexarm.runtime.kinematics import load
    return load(name)


FORBIDDEN = ("sympy", "casadi", "scipy", "flexarm.derive", "flexarm.sim", "flexarm.diagnose")


def test_controller_from_generated_imports_nothing_symbolic():
    """A fresh interpreter: the controller of feng3 (predictive, so the statics load too) from
    generated/feng3/ alone, one rigid command and one loop step; then sys.modules is checked."""
    code = f"""
import sys
import numpy as np
from flexarm.runtime.controller import Controller
c = Controller.from_generated("feng3", predictive=True, branch=-1)
c.reset((40.0, 20.0, 0.0))
q = c.rigid_command((40.0, 20.0, 0.0))
s = c.step(q, np.full((3, 2), 1e-5))
assert s.status.name == "MOVE" and c.predictor.payload is not None, s.status
bad = sorted(m for m in sys.modules if any(m == f or m.startswith(f + ".") for f in {FORBIDDEN!r}))
print(bad)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout


def test_simulation_takes_the_generated_params_or_derives_them_in_memory():
    from flexarm.derive.codegen import arm_params
    from flexarm.sim.experiment import params_for
    text = (REPO / "arms" / "feng3.yaml").read_text()
    assert params_for(loads_arm(text)).Z.tolist() == rp.load("feng3").Z.tolist()
    soft = loads_arm(text.replace("10e6*pi", "0.1e6*pi"))
    p = params_for(soft)
    assert p.arm_sha256 != rp.load("feng3").arm_sha256
    assert p.Z.tolist() == arm_params(soft)["Z"]
    # a 100 times softer rod: the same Z1 (strain to deflection is geometry), 100 times the Z3
    np.testing.assert_allclose(p.Z[:, 0], rp.load("feng3").Z[:, 0], rtol=1e-12)
    np.testing.assert_allclose(p.Z[:, 2], 100 * rp.load("feng3").Z[:, 2], rtol=1e-12)


def test_tables_x_xi_from_the_generated_controller():
    """Controller.from_generated drives the plant to the same commands as the sim's own Setup."""
    from flexarm.sim.experiment import Setup, point_to_point
    setup = Setup.of(load_arm(REPO / "arms" / "feng3.yaml"), branch=-1)
    for pred in (False, True):
        ours = point_to_point(setup, (40.0, 20.0, 0.0), 10.0, predictive=pred)
        gen = point_to_point(setup, (40.0, 20.0, 0.0), 10.0,
                             controller=Controller.from_generated("feng3", predictive=pred, branch=-1))
        assert gen.status == ours.status == Status.CONVERGED
        assert gen.iterations == ours.iterations and np.array_equal(gen.q, ours.q)
