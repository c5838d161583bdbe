"""The beam model of one link against independent references.

- Table I's bar against Table III's theoretical row, and the uniform closed forms against a
  second derivation in this file (textbook cantilever formulas, superposition): SymPy identities.
- Random profiles of four kinds: the symbolic Z against scipy quadrature written here (virtual
  loadings and a least-squares solve, not beam.py's formulas), the compliance and the gauge
  strains against the finite-element cantilever of tests/fe_beam.py.
- The quadrature fallback: a profile SymPy cannot integrate, a timeout, a worker thread.
"""
from __future__ import annotations

import functools
import json
import math
import pathlib
import threading

import numpy as np
import pytest
import sympy as sp
from scipy import integrate

from flexarm.derive import beam
from flexarm.derive.armfile import load_arm, loads_arm
from tests.support import HARD, cli

import fe_beam

ROOT = pathlib.Path(__file__).resolve().parents[1]
N_RANDOM = 20                     # profiles of each kind
Z_REL = 1e-9                      # symbolic vs quadrature
FE_REL = 1e-4                     # symbolic vs finite elements (tip values)
FE_STRAIN_REL = 1e-4             # FE strains from element end moments


# --------------------------------------------------------------------------- Table I / III

def test_table_i_bar_gives_table_iii_theoretical():
    b = beam.link_beam(load_arm(ROOT / "arms" / "alu_bar.yaml").links[0])
    assert b.method == "symbolic"
    np.testing.assert_allclose(b.Z, (133.33, 666.67, 0.0, 40.0, 40.0, 0.0), atol=0.01)


def textbook_uniform_z():
    """Z1..Z6 of a uniform cantilever from handbook formulas (tip force P, tip moment M, uniform
    load w: deflections P L^3/3EI, M L^2/2EI, w L^4/8EI; rotations P L^2/2EI, M L/EI, w L^3/6EI)
    and the flexure formula for the gauges, eliminating (Ft, M0) with sympy.solve."""
    L, H1, H2, U1, U2, EI, G = beam.uniform_symbols()
    F, M, cc, e1, e2 = sp.symbols("F M cc e1 e2")
    w = cc * G
    D = F * L**3 / (3 * EI) + M * L**2 / (2 * EI) + w * L**4 / (8 * EI)
    th = F * L**2 / (2 * EI) + M * L / EI + w * L**3 / (6 * EI)
    strain = [U / EI * (F * H + M + w * H**2 / 2) for H, U in ((H1, U1), (H2, U2))]
    sol = sp.solve([strain[0] - e1, strain[1] - e2], [F, M], dict=True)[0]
    D, th = sp.expand(D.subs(sol)), sp.expand(th.subs(sol))
    return tuple(sp.diff(expr, v) for expr in (D, th) for v in (e1, e2, cc))


def test_uniform_closed_forms_are_identities():
    derived = beam.uniform_symbolic().Z
    for k, (a, b) in enumerate(zip(derived, textbook_uniform_z()), 1):
        assert sp.simplify(a - b) == 0, f"Z{k}: {a} vs {b}"


def test_uniform_closed_forms_match_thesis_eqs_2_17_2_18_2_20_2_21():
    """The legible parts of eqs. (2.17)-(2.21), with one U per gauge (the thesis has U1 = U2)."""
    L, H1, H2, U1, U2, EI, G = beam.uniform_symbols()
    typed = {0: L**2 / (U1 * (H1 - H2)) * (L / 3 - H2 / 2),
             1: L**2 / (U2 * (H1 - H2)) * (H1 / 2 - L / 3),
             3: L / (U1 * (H1 - H2)) * (L / 2 - H2),
             4: L / (U2 * (H1 - H2)) * (H1 - L / 2)}
    Z = beam.uniform_symbolic().Z
    for k, e in typed.items():
        assert sp.simplify(Z[k] - e) == 0


def test_bar_with_own_weight_z3_z6_equal_closed_form():
    rho = 0.0975                                  # lbf/in^3, aluminium (thesis README)
    G = rho * math.pi * 0.25**2
    arm = loads_arm(f"""name: bar
links:
  - length: 20.0
    EI: "10e6*pi*0.25**4/4"
    weight_per_length: "{rho}*pi*0.25**2"
    gauges: [{{at: 5.0, offset: 0.25}}, {{at: 15.0, offset: 0.25}}]
""")
    b = beam.link_beam(arm.links[0])
    L, H1, H2, U1, U2, EI, Gs = beam.uniform_symbols()
    vals = {L: 20, H1: 5, H2: 15, U1: sp.Rational(1, 4), U2: sp.Rational(1, 4),
            EI: 10**7 * sp.pi / 4 / 256, Gs: sp.Rational(str(rho)) * sp.pi / 16}
    ref = [float(z.subs(vals)) for z in textbook_uniform_z()]
    assert b.Z[2] == pytest.approx(ref[2], rel=1e-12) and b.Z[5] == pytest.approx(ref[5], rel=1e-12)
    np.testing.assert_allclose(b.Z, ref, rtol=1e-12)
    assert ref[2] == pytest.approx(G * 20**2 * (6 * 75 - 4 * 5 * 20 - 4 * 15 * 20 + 3 * 400)
                                   / (24 * 1e7 * math.pi * 0.25**4 / 4), rel=1e-12)
    # rounded as in Table III: the self-weight terms are 0 to the printed precision
    assert round(b.Z[2], 2) == 0.0 and round(b.Z[5], 2) == 0.0


def test_torsion_is_a_term_of_the_same_energy():
    L, *_ , EI, G = beam.uniform_symbols()
    K = sp.Symbol("K", positive=True)
    sym = beam.derive_symbolic([(0, L, EI)], [(0, L, G)], K=K)
    assert sp.simplify(sym.torsion - beam.T * L / K) == 0
    # and bending from the same functional: U = 1/2 C : (loads loads^T) for the tip loads
    U = sym.energy.doit()
    assert sp.simplify(sp.diff(U, beam.Ft) - sym.D) == 0
    assert sp.simplify(sym.D.subs({beam.M0: 0, beam.c: 0}) - beam.Ft * L**3 / (3 * EI)) == 0


# --------------------------------------------------------------------------- random profiles

def _f(x):
    return repr(float(f"{x:.6g}"))


def random_case(kind: str, seed: int):
    """(arm text, EI(l), G(l), gauges, breaks) with EI and G as plain Python functions of the
    same numbers: the references below never see the parser."""
    rng = np.random.default_rng([KINDS.index(kind), seed])
    L = float(_f(rng.uniform(5, 40)))
    H1, H2 = (float(_f(rng.uniform(lo, hi) * L)) for lo, hi in ((0.05, 0.45), (0.55, 0.95)))
    U1, U2 = (float(_f(rng.uniform(0.1, 1.0))) for _ in range(2))
    breaks = []
    if kind == "uniform":
        ei, g = float(_f(10 ** rng.uniform(4, 7))), float(_f(rng.uniform(0, 0.5)))
        EI_yaml, G_yaml = _f(ei), _f(g)                        # plain YAML numbers
        EI, G = (lambda x, v=ei: v), (lambda x, v=g: v)
    elif kind == "tapered":
        E, rho = float(_f(10 ** rng.uniform(6.5, 7.5))), float(_f(rng.uniform(0.05, 0.3)))
        a = float(_f(rng.uniform(0.2, 0.6)))
        b = float(_f(rng.uniform(-0.5, 1.0) * a / L))        # root thicker or thinner than the tip
        n = int(rng.choice([2, 3, 4]))
        EI_yaml = json.dumps(f"{_f(E)}*pi*({_f(a)} + {_f(b)}*l)**{n}/4")
        G_yaml = json.dumps(f"{_f(rho)}*pi*({_f(a)} + {_f(b)}*l)**2")
        EI = lambda x: E * math.pi * (a + b * x) ** n / 4
        G = lambda x: rho * math.pi * (a + b * x) ** 2
    elif kind == "stepped":
        nseg = int(rng.integers(2, 5))
        cuts = np.sort(rng.uniform(0.1, 0.9, nseg - 1)) * L
        cuts = [float(_f(v)) for v in cuts] + [L]
        vals = [float(_f(10 ** rng.uniform(4.5, 6.5))) for _ in range(nseg)]
        slopes = [float(_f(rng.uniform(-0.5, 1.0) / L)) if rng.random() < 0.5 else 0.0 for _ in range(nseg)]
        gcut = float(_f(rng.uniform(0.2, 0.8) * L))
        g0, g1, gs = (float(_f(rng.uniform(0.01, 0.3))) for _ in range(3))
        gs = float(_f(gs / L))
        segs = ", ".join(f"{{until: {_f(u)}, value: " + (f"\"{_f(v)}*(1 + {_f(s)}*l)\"}}" if s else f"{_f(v)}}}")
                         for u, v, s in zip(cuts, vals, slopes))
        EI_yaml = f"[{segs}]"
        G_yaml = f"[{{until: {_f(gcut)}, value: {_f(g0)}}}, {{until: {_f(L)}, value: \"{_f(g1)} + {_f(gs)}*l\"}}]"
        bounds = [0.0] + cuts

        def EI(x):
            for lo, hi, v, s in zip(bounds[:-1], bounds[1:], vals, slopes):
                if x <= hi:
                    return v * (1 + s * x)
            return vals[-1] * (1 + slopes[-1] * x)
        G = lambda x: g0 if x <= gcut else g1 + gs * x
        breaks = cuts[:-1] + [gcut]
        # a gauge on a step is refused by the reader: keep them inside segments
        for cut in cuts[:-1]:
            if abs(H1 - cut) < 1e-3 * L or abs(H2 - cut) < 1e-3 * L:
                return random_case(kind, seed + 1000)
    elif kind == "polyweight":
        deg = int(rng.integers(1, 4))
        coef = [float(_f(rng.uniform(0.01, 0.3) / L**k)) for k in range(deg + 1)]
        ei, s = float(_f(10 ** rng.uniform(4, 7))), float(_f(rng.uniform(0, 1) / L))
        if rng.random() < 0.5:
            EI_yaml = json.dumps(f"{_f(ei)}*(1 + {_f(s)}*l)")
        else:
            EI_yaml, s = _f(ei), 0.0
        G_yaml = json.dumps(" + ".join(f"{_f(c)}*l**{k}" for k, c in enumerate(coef)))
        EI = lambda x: ei * (1 + s * x)
        G = lambda x: sum(c * x**k for k, c in enumerate(coef))
    else:
        raise ValueError(kind)
    text = (f"name: r\nlinks:\n  - length: {_f(L)}\n    EI: {EI_yaml}\n"
            f"    weight_per_length: {G_yaml}\n"
            f"    gauges: [{{at: {_f(H1)}, offset: {_f(U1)}}}, {{at: {_f(H2)}, offset: {_f(U2)}}}]\n")
    return text, L, EI, G, ((H1, U1), (H2, U2)), breaks


def quadrature_reference(L, EI, G, gauges, breaks):
    """Compliance, strains and Z by scipy quadrature of Castigliano's integrals (conventions.md):
    M(l) = -Ft l - M0 - c W(l), D = int M dM/dFt / EI, dth = int M dM/dM0 / EI,
    eps = -M(H) U / EI(H). Z from three virtual loadings and a linear solve."""
    pts = sorted(set(breaks))

    def q(f, a, b):
        inner = [p for p in pts if a < p < b]
        return integrate.quad(f, a, b, points=inner or None, limit=400, epsabs=0, epsrel=1e-13)[0]

    def W(x):
        return q(lambda t: G(t) * (x - t), 0.0, x) if x > 0 else 0.0

    def moment(x, Ft, M0, c):
        return -Ft * x - M0 - c * W(x)

    def tip(Ft, M0, c):
        D = q(lambda x: moment(x, Ft, M0, c) * (-x) / EI(x), 0.0, L)
        th = q(lambda x: moment(x, Ft, M0, c) * (-1.0) / EI(x), 0.0, L)
        return D, th

    def strains(Ft, M0, c):
        return [-moment(H, Ft, M0, c) * U / EI(H) for H, U in gauges]

    loads = np.eye(3)
    comp = np.array([tip(*v) for v in loads]).T                   # 2x3
    sens = np.array([strains(*v) for v in loads]).T               # 2x3
    # virtual calibration: deflections = [eps1 eps2 c] @ (Z1 Z2 Z3 | Z4 Z5 Z6)
    X = np.column_stack([sens.T, loads[:, 2]])                    # rows: loadings
    Z = np.linalg.solve(X, comp.T)                                # 3x2
    return comp, sens, tuple(Z[:, 0]) + tuple(Z[:, 1])


KINDS = ("uniform", "tapered", "stepped", "polyweight")
CASES = [(k, s) for k in KINDS for s in range(N_RANDOM)]


@functools.lru_cache(maxsize=None)
def derived(kind, seed):
    text, L, EI, G, gauges, breaks = random_case(kind, seed)
    arm = loads_arm(text, f"<{kind} {seed}>")
    return arm, beam.link_beam(arm.links[0], timeout=60.0), (L, EI, G, gauges, breaks)


def _rel_by_row(a, b, scale):
    return np.max(np.abs(np.asarray(a) - np.asarray(b)) / scale)


@pytest.mark.parametrize("kind, seed", CASES, ids=[f"{k}-{s}" for k, s in CASES])
def test_random_profile_symbolic_equals_quadrature(kind, seed):
    arm, b, (L, EI, G, gauges, breaks) = derived(kind, seed)
    assert b.method == "symbolic", b.notes
    comp, sens, Z = quadrature_reference(L, EI, G, gauges, breaks)
    np.testing.assert_allclose(b.compliance, comp, rtol=Z_REL)
    np.testing.assert_allclose(b.sensitivity, sens, rtol=Z_REL, atol=Z_REL * np.abs(sens).max())
    # Z3 and Z6 are differences that can nearly cancel: compare each Z on the scale of its row
    # (strain terms) and of the own-weight deflection it corrects (Z3, Z6).
    z, zr = np.array(b.Z), np.array(Z)
    for idx, scale in (((0, 1), max(abs(zr[0]), abs(zr[1]))), ((3, 4), max(abs(zr[3]), abs(zr[4]))),
                       ((2,), max(abs(comp[0, 2]), 1e-300)), ((5,), max(abs(comp[1, 2]), 1e-300))):
        if kind == "uniform" and idx in ((2,), (5,)) and comp[0, 2] == 0:
            continue
        assert _rel_by_row(z[list(idx)], zr[list(idx)], scale) < Z_REL, (idx, z, zr)


@pytest.mark.parametrize("kind, seed", CASES, ids=[f"{k}-{s}" for k, s in CASES])
def test_random_profile_matches_finite_elements(kind, seed):
    arm, b, (L, EI, G, gauges, breaks) = derived(kind, seed)
    probes = [H for H, _ in gauges]
    for col, load in enumerate(({"Ft": 1.0}, {"M0": 1.0}, {"c": 1.0})):
        D, th, curv = fe_beam.cantilever(L, EI, G, breaks=breaks, probes=probes, **load)
        if col == 2 and D == 0:
            assert b.compliance[0, 2] == 0
            continue
        assert b.compliance[0, col] == pytest.approx(D, rel=FE_REL)
        assert b.compliance[1, col] == pytest.approx(th, rel=FE_REL)
        # strain on the gauge's side: U * v'' (v the sag) equals -M U / EI
        for j, ((H, U), k) in enumerate(zip(gauges, curv)):
            assert b.sensitivity[j, col] == pytest.approx(U * k, rel=FE_STRAIN_REL, abs=1e-9 * abs(U * k) + 1e-18)


def test_random_profiles_really_vary():
    """Guard against a generator that silently makes every case uniform."""
    for kind in ("tapered", "stepped", "polyweight"):
        arm, *_ = derived(kind, 0)
        k = arm.links[0]
        assert not (k.EI.is_constant and k.weight.is_constant)
    assert len(derived("stepped", 1)[0].links[0].EI.segments) >= 2


# --------------------------------------------------------------------------- fallback

def hard_arm(ei=HARD):
    return loads_arm(f"""name: hard
links:
  - length: 12.0
    EI: "{ei}"
    weight_per_length: "0.05 + 0.002*l"
    gauges: [{{at: 2.0, offset: 0.3}}, {{at: 9.0, offset: 0.3}}]
""")


def test_fallback_when_sympy_finds_no_closed_form():
    # SymPy leaves l**k/(2 + l*exp(-l)) unevaluated within a second; HARD's integrals it gives
    # up on after 14-19 s (HARD is for the timeouts, where SymPy must still be at work)
    link = hard_arm("1e6*(2 + l*exp(-l))").links[0]
    b = beam.link_beam(link, timeout=60.0)
    assert b.method == "numeric" and any("left an integral unevaluated" in n for n in b.notes), b.notes
    comp, sens, Z = quadrature_reference(12.0, lambda x: 1e6 * (2 + x * math.exp(-x)),
                                         lambda x: 0.05 + 0.002 * x, ((2.0, 0.3), (9.0, 0.3)), [])
    np.testing.assert_allclose(b.compliance, comp, rtol=Z_REL)
    np.testing.assert_allclose(b.Z, Z, rtol=Z_REL, atol=Z_REL * np.abs(Z).max())


def test_timeout_falls_back_and_agrees_with_the_closed_form():
    link = hard_arm("1e7*pi*(0.4 + 0.01*l)**4/4").links[0]
    closed = beam.link_beam(link, timeout=60.0)
    timed_out = beam.link_beam(link, timeout=1e-3)
    assert closed.method == "symbolic"
    assert timed_out.method == "numeric" and any("within" in n for n in timed_out.notes)
    np.testing.assert_allclose(timed_out.compliance, closed.compliance, rtol=Z_REL)
    np.testing.assert_allclose(timed_out.Z, closed.Z, rtol=Z_REL)


def test_timeout_works_off_the_main_thread():
    link = hard_arm("1e7*pi*(0.4 + 0.01*l)**4/4").links[0]
    box = {}
    th = threading.Thread(target=lambda: box.update(b=beam.link_beam(link, timeout=1e-3)))
    th.start()
    th.join(300)                       # hang guard only
    assert not th.is_alive()
    assert box["b"].method == "numeric"


def test_timeout_through_the_cli(tmp_path):
    (tmp_path / "t.yaml").write_text(f"""name: t
links:
  - length: 12.0
    EI: "{HARD}"
    weight_per_length: 0.05
    gauges: [{{at: 2.0, offset: 0.3}}, {{at: 9.0, offset: 0.3}}]
""")
    out = cli(["zconstants", "t.yaml", "--json", "--timeout", "0.5"], tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    link = json.loads(out.stdout)["links"][0]
    assert link["method"] == "numeric" and link["notes"]
    assert len(link["Z"]) == 6 and all(math.isfinite(z) for z in link["Z"])


# --------------------------------------------------------------------------- general profile

def _canonical(expr):
    """Integrals split over sums with constants pulled out, so equal integrals are equal atoms."""
    def split(integral):
        (var, *_), = integral.limits
        out = sp.Integer(0)
        for term in sp.Add.make_args(sp.expand(integral.function)):
            k, g = term.as_independent(var, as_Add=False)
            out += k * sp.Integral(g, *integral.limits)
        return out
    prev = None
    while prev != expr:
        prev, expr = expr, expr.replace(lambda x: isinstance(x, sp.Integral), split)
    return expr


def test_general_profile_gives_eqs_2_15_2_16():
    """Eqs. (2.15)-(2.16) for arbitrary EI(l), G(l), typed from the thesis (the OCR's Z1..Z6
    with one U per gauge), against the forms derived from the energy."""
    L, H1, H2, U1, U2, _, _ = beam.uniform_symbols()
    EI, G = sp.Function("EI"), sp.Function("G")
    l, t = beam.l, beam.t
    I = [sp.Integral(l**k / EI(l), (l, 0, L)) for k in range(3)]
    W = lambda H: sp.Integral(G(t) * (H - t), (t, 0, H))
    JW = [sp.Integral(l**k * sp.Integral(G(t) * (l - t), (t, 0, l)) / EI(l), (l, 0, L)) for k in range(2)]
    typed = [EI(H1) / (U1 * (H1 - H2)) * (I[2] - H2 * I[1]),
             EI(H2) / (U2 * (H1 - H2)) * (H1 * I[1] - I[2]),
             (W(H1) * (-I[2] + H2 * I[1]) + W(H2) * (I[2] - H1 * I[1])) / (H1 - H2) + JW[1],
             EI(H1) / (U1 * (H1 - H2)) * (I[1] - H2 * I[0]),
             EI(H2) / (U2 * (H1 - H2)) * (-I[1] + H1 * I[0]),
             (W(H1) * (-I[1] + H2 * I[0]) + W(H2) * (I[1] - H1 * I[0])) / (H1 - H2) + JW[0]]
    derived = beam.general_symbolic().Z
    for k, (a, b) in enumerate(zip(derived, typed), 1):
        assert sp.simplify(_canonical(a) - _canonical(b)) == 0, f"Z{k}"
