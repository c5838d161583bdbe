"""Identification of Z1..Z6 from calibration loadings (thesis ch. III, `flexarm identify`).

References: the thesis' own identified constants (Tables III, VI) from its loadings (Tables II,
V); loadings simulated here with textbook cantilever formulas (which must give back the Z that
the beam model derives); the ordinary least-squares formulas and a Monte Carlo for the standard
errors; and the identifiability the loadings allow (one orientation, c = 0, one load place).
"""
from __future__ import annotations

import csv
import io
import json
import math
import pathlib

import numpy as np
import pytest

from flexarm.derive import beam, identify
from flexarm.data import THESIS_TABLES
from flexarm.derive.armfile import loads_arm
from tests.support import cli

ROOT = pathlib.Path(__file__).resolve().parents[1]
TABLES = THESIS_TABLES                   # copies of ../shared/thesis/tables, shipped with flexarm
HEADER = list(identify.REQUIRED)


def table(name):
    with open(TABLES / name) as fh:
        rows = list(csv.DictReader(fh))
    return rows


def thesis_z(name, source):
    return [float(v) for k, v in next(r for r in table(name) if r["source"] == source).items() if k != "source"]


# --------------------------------------------------------------------------- the thesis

def test_table_ii_gives_table_iii_experimental():
    ld = identify.read_loadings(TABLES / "table02_aluminum_identification.csv")
    f = identify.fit(ld)
    ref = thesis_z("table03_aluminum_z.csv", "experimental")
    for k in (0, 1):
        assert f.Z[k] == pytest.approx(ref[k], rel=0.005)
    assert abs(f.Z[2] - ref[2]) <= 0.002
    for k in (3, 4):
        assert f.Z[k] == pytest.approx(ref[k], rel=0.03)
    assert round(f.Z[5], 2) == ref[5]                          # printed as 0
    # three loadings, three unknowns: exact, and no standard errors (null, not zero)
    assert f.dof == 0 and f.stderr == [None] * 6
    assert np.abs(f.residuals).max() < 1e-12
    assert any("exactly determined" in n for n in f.notes)
    assert any("offset" in n and "one orientation" in n for n in f.notes)


def test_table_v_gives_table_vi():
    f = identify.fit(identify.read_loadings(TABLES / "table05_composite_identification.csv"))
    ref = thesis_z("table06_composite_z.csv", "identified")
    for k in (0, 1):
        assert f.Z[k] == pytest.approx(ref[k], rel=0.005)
    for k in (3, 4):
        assert f.Z[k] == pytest.approx(ref[k], rel=0.01)
    # the all-zero first loading pins the intercepts to 0, as printed
    assert abs(f.Z[2]) < 1e-12 and abs(f.Z[5]) < 1e-12


def test_cli_json_shape():
    out = cli(["identify", TABLES / "table02_aluminum_identification.csv", "--json"], timeout=300)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert len(doc["Z"]) == 6 and len(doc["stderr"]) == 6 and len(doc["residuals"]) == 3
    assert doc["stderr"] == [None] * 6
    assert doc["condition"] > 1 and math.isfinite(doc["condition"])
    assert doc["Z"][0] == pytest.approx(144.17, abs=0.01) and doc["Z"][1] == pytest.approx(700.68, abs=0.01)


# --------------------------------------------------------------------------- simulated loadings

L, H1, H2, U, EI, G = 20.0, 5.0, 15.0, 0.25, 1e7 * math.pi * 0.25**4 / 4, 0.0975 * math.pi * 0.25**2


def textbook_loading(P, A, theta_deg):
    """A weight P hung at lever A beyond the tip (Ft = P c, M0 = P A c, Fig. 8) on the bar of
    Table I with its own weight, at orientation theta."""
    c = math.cos(math.radians(theta_deg))
    return textbook_tip(P * c, P * A * c, c)


def textbook_tip(Ft, M0, c):
    """Handbook cantilever formulas (tip force, tip moment, uniform load c*G) and the flexure
    formula at the gauges."""
    w = G * c
    D = Ft * L**3 / (3 * EI) + M0 * L**2 / (2 * EI) + w * L**4 / (8 * EI)
    th = Ft * L**2 / (2 * EI) + M0 * L / EI + w * L**3 / (6 * EI)
    eps = [U / EI * (Ft * H + M0 + w * H**2 / 2) for H in (H1, H2)]
    return eps, D, th


def loadings_csv(rows, theta=True):
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(HEADER + (["theta_deg"] if theta else []))
    for k, (P, A, t, eps, D, th) in enumerate(rows, 1):
        w.writerow([k, P, A, repr(eps[0] * 1e6), repr(eps[1] * 1e6), repr(D), repr(th)] + ([t] if theta else []))
    return buf.getvalue()


def simulate(groups, rng=None, noise=(0.0, 0.0)):
    rows = []
    for P, A, t in groups:
        eps, D, th = textbook_loading(P, A, t)
        if rng is not None:
            D += rng.normal(0, noise[0])
            th += rng.normal(0, noise[1])
        rows.append((P, A, t, eps, D, th))
    return rows


# Table VII's orientations and load places, two weights each
GROUPS = [(P, A, t) for t in (0, 9, 50, 70, -12) for A in (0.2, 10, 21) for P in (0.8, 1.4)]


def derived_bar_z():
    arm = loads_arm(f"""name: bar
links:
  - length: {L}
    EI: "1e7*pi*0.25**4/4"
    weight_per_length: "0.0975*pi*0.25**2"
    gauges: [{{at: {H1}, offset: {U}}}, {{at: {H2}, offset: {U}}}]
""")
    return beam.link_beam(arm.links[0]).Z


def test_exact_loadings_give_back_the_derived_z():
    f = identify.fit(identify.parse_loadings(loadings_csv(simulate(GROUPS))))
    assert f.rank == 3 and f.dof == len(GROUPS) - 3 and not f.undetermined
    np.testing.assert_allclose(f.Z, derived_bar_z(), rtol=1e-8)
    assert np.abs(f.residuals).max() < 1e-12
    assert all(s is not None and s < 1e-9 * max(1.0, abs(z)) for s, z in zip(f.stderr, f.Z))
    assert not any("one orientation" in n for n in f.notes)


def test_standard_errors_are_the_ols_ones_and_match_monte_carlo():
    rng = np.random.default_rng(7)
    noise = (0.01, 0.0005)
    fits, reported = [], []
    for _ in range(300):
        ld = identify.parse_loadings(loadings_csv(simulate(GROUPS, rng, noise)))
        f = identify.fit(ld)
        fits.append(f.Z)
        reported.append(f.stderr)
    # textbook OLS on the last data set: s^2 (X^T X)^-1 with s^2 = RSS / (n - p)
    X = np.column_stack([ld.eps[:, 0], ld.eps[:, 1], ld.c])
    for j, y in enumerate((ld.dLt, ld.dtheta)):
        b, *_ = np.linalg.lstsq(X, y, rcond=None)
        s2 = np.sum((y - X @ b) ** 2) / (len(y) - 3)
        se = np.sqrt(np.diag(s2 * np.linalg.inv(X.T @ X)))
        np.testing.assert_allclose(f.Z[3 * j:3 * j + 3], b, rtol=1e-9)
        np.testing.assert_allclose(f.stderr[3 * j:3 * j + 3], se, rtol=1e-9)
    spread = np.std(np.array(fits), axis=0, ddof=1)
    mean_se = np.mean(np.array(reported, dtype=float), axis=0)
    np.testing.assert_allclose(mean_se, spread, rtol=0.15)
    # and the estimates are unbiased within their Monte Carlo error
    assert np.all(np.abs(np.mean(fits, axis=0) - derived_bar_z()) < 4 * spread / math.sqrt(len(fits)))


def test_one_orientation_ties_z3_z6_to_an_offset():
    groups = [g for g in GROUPS if g[2] == 0]
    ld = identify.parse_loadings(loadings_csv(simulate(groups)))
    plain = identify.fit(ld)
    assert plain.rank == 3                                    # Z3 as the intercept
    assert any("cannot be told apart from a constant offset" in n for n in plain.notes)
    with_offset = identify.fit(ld, offset=True)
    assert with_offset.rank == 3 and set(with_offset.undetermined) == {"Z3", "Z6", "dLt offset", "dtheta offset"}
    assert with_offset.Z[2] is None and with_offset.Z[5] is None
    np.testing.assert_allclose([with_offset.Z[k] for k in (0, 1, 3, 4)],
                               [derived_bar_z()[k] for k in (0, 1, 3, 4)], rtol=1e-8)
    assert any("Z3" in t and "dLt offset" in t for t in with_offset.ties)


def test_two_orientations_separate_z3_from_the_offset():
    groups = [g for g in GROUPS if g[2] in (0, 50)]
    rows = simulate(groups)
    shifted = [(P, A, t, eps, D + 0.05, th - 0.002) for P, A, t, eps, D, th in rows]   # zeroing error
    f = identify.fit(identify.parse_loadings(loadings_csv(shifted)), offset=True)
    assert f.rank == 4 and not f.undetermined
    np.testing.assert_allclose(f.Z, derived_bar_z(), rtol=1e-7)
    assert f.offset == pytest.approx((0.05, -0.002), abs=1e-10)


def test_vertical_link_cannot_determine_z3_z6():
    """Link vertical (c = 0): loaded sideways (a string over a pulley), its weight does not bend it."""
    rows = [(F, A, 90, *textbook_tip(F, F * A, 0.0)) for F in (0.5, 1.2) for A in (0.2, 10, 21)]
    f = identify.fit(identify.parse_loadings(loadings_csv(rows)))
    assert f.Z[2] is None and f.Z[5] is None and f.stderr[2] is None
    assert set(f.undetermined) == {"Z3", "Z6"}
    np.testing.assert_allclose([f.Z[k] for k in (0, 1, 3, 4)], [derived_bar_z()[k] for k in (0, 1, 3, 4)], rtol=1e-8)
    assert any("c = 0" in n for n in f.notes)


def test_one_load_place_and_orientation_cannot_separate_anything():
    """eps1, eps2 and c are then all affine in P alone: the design has rank 2."""
    groups = [(P, 10, 0) for P in (0.5, 1.0, 1.5, 2.0)]
    f = identify.fit(identify.parse_loadings(loadings_csv(simulate(groups))))
    assert f.rank == 2 and set(f.undetermined) == set(identify.Z_NAMES)
    assert f.Z == [None] * 6 and f.ties


def test_default_orientation_is_horizontal():
    rows = simulate([g for g in GROUPS if g[2] == 0])
    a = identify.fit(identify.parse_loadings(loadings_csv(rows, theta=False)))
    b = identify.fit(identify.parse_loadings(loadings_csv(rows, theta=True)))
    assert a.Z == b.Z


# --------------------------------------------------------------------------- bad input

GOOD = "load,P_lbf,A_in,eps1_microstrain,eps2_microstrain,dLt_in,dtheta_rad\n1,3.5,0,178,504,0.39,0.027\n"

BAD = [
    ("missing-column", GOOD.replace(",dtheta_rad", "").replace(",0.027", ""), ":1:", "dtheta_rad", "missing"),
    ("unknown-column", GOOD.replace("A_in", "A_mm"), ":1:", "A_mm", "unknown column"),
    ("not-a-number", GOOD + "2,6.7,15,1124,abc,1.37,0.111\n", ":3:", "eps2_microstrain", "expected a number"),
    ("not-finite", GOOD + "2,6.7,15,1124,1708,inf,0.111\n", ":3:", "dLt_in", "finite"),
    ("short-row", GOOD + "2,6.7,15,1124\n", ":3:", "", "fields"),
    ("empty-id", GOOD + ",6.7,15,1124,1708,1.37,0.111\n", ":3:", "load", "empty"),
    ("bad-theta", GOOD.replace("dtheta_rad\n", "dtheta_rad,theta_deg\n").replace("0.027\n", "0.027,north\n"),
     ":2:", "theta_deg", "expected a number"),
    ("header-only", GOOD.splitlines()[0] + "\n", ":1:", "", "no loadings"),
    ("empty-file", "", "", "", "empty"),
    ("column-twice", GOOD.replace("A_in,", "A_in,A_in,").replace(",0,178", ",0,0,178"), ":1:", "A_in", "twice"),
]


@pytest.mark.parametrize("text, where, column, words", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_csv_exit_2_names_line_and_column(tmp_path, text, where, column, words):
    (tmp_path / "l.csv").write_text(text)
    out = cli(["identify", "l.csv"], tmp_path, timeout=300)
    assert out.returncode == 2, out.stdout + out.stderr
    msg = out.stderr.strip()
    assert "Traceback" not in msg and len(msg.splitlines()) == 1
    assert f"l.csv{where}" in msg, msg
    if column:
        assert f" {column}:" in msg, msg
    assert words in msg, msg


def test_missing_file(tmp_path):
    out = cli(["identify", "none.csv"], tmp_path, timeout=300)
    assert out.returncode == 2 and "none.csv" in out.stderr
