"""The open-world proof: its generator is independent of the diagnosis, reproducible, and every
family of physics it conceals is really in the recordings; the PySINDy anchor recovers a sparse
truth; a small `prove --open-world` run gives the table. The full run is reported, not tested."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from flexarm.conventions import history_directions
from tests.support import REPO, cli, imported_names
from flexarm.diagnose.proofs import generate_open as G
from flexarm.diagnose.proofs import prove_open as P
from flexarm.sim.plant import Plant

ROOT = REPO
SEED = 5


@pytest.fixture(scope="module")
def arm_set():
    return G.arms()


@pytest.fixture(scope="module")
def cases(arm_set):
    return {f: G.make_case(i, SEED, f, arm_set=arm_set) for i, f in enumerate(G.ALL_FAMILIES)}


def test_open_generator_does_not_use_the_diagnosis():
    imported = imported_names(ROOT / "diagnose" / "proofs" / "generate_open.py")
    ours = {m for m in imported if m.startswith("flexarm")}
    assert ours, imported
    assert all(m.startswith(("flexarm.sim.plant", "flexarm.derive.armfile", "flexarm.vocabulary")) for m in ours), ours
    others = {m.split(".")[0] for m in imported if not m.startswith("flexarm")}
    assert others <= {"__future__", "io", "math", "dataclasses", "pathlib", "numpy", "yaml"}, others


def test_the_two_link_arm_is_the_closed_proofs(arm_set):
    from flexarm.diagnose.proofs import generate as closed
    assert arm_set["bench2"].links == closed.arms()["bench2"].links


def test_cases_are_reproducible_and_realistic(arm_set):
    a = G.make_case(4, 9, "transmission_error", arm_set=arm_set)
    b = G.make_case(4, 9, "transmission_error", arm_set=arm_set)
    c = G.make_case(5, 9, "transmission_error", arm_set=arm_set)
    assert (a.a.csv, a.b.csv, a.term) == (b.a.csv, b.b.csv, b.term)
    assert a.a.csv != c.a.csv and a.a.csv != a.b.csv
    for rec in (a.a, a.b):
        assert 40 <= rec.n_poses <= 120
        header, data = _table(rec.csv)
        q = data[:, [header.index(f"q{i}") for i in range(1, (3 if a.arm_name == "feng3" else 2) + 1)]]
        assert np.allclose(q * 100, np.round(q * 100))               # 0.01 deg encoders
        assert len(set(data[:, header.index("payload")])) >= 2
    declared = [G.make_case(k, 9, None, declared=k % 2 == 0, arm_set=arm_set) for k in range(4)]
    assert [("# noise: x=0.005" in d.a.csv, "# noise:" in d.b.csv) for d in declared] == \
        [(True, True), (False, False)] * 2
    assert all(d.term is None and d.place == {} for d in declared)


def test_recordings_are_read_with_their_noise_and_columns(cases, arm_set):
    from flexarm.diagnose.recording import parse_recording
    case = cases["thermal_expansion"]
    arm = arm_set[case.arm_name]
    for rec in (case.a, case.b):
        r = parse_recording(rec.csv, arm, path="x.csv")
        assert "temperature" in r.extra and r.n == rec.n_poses
        if case.declared:
            assert r.noise["x"] == pytest.approx(G.NOISE_POSE)


def _table(csv):
    rows = [l.split(",") for l in csv.splitlines() if l and not l.startswith("#")]
    return rows[0], np.array(rows[1:], dtype=float)


def _smoother_r2(v, d, w, k=4):
    """Leave-one-out share of d (weights w) that the 2k nearest neighbours in v predict."""
    o = np.argsort(v, kind="stable")
    v, d, w = v[o], d[o], w[o]
    pred = np.empty_like(d)
    for i in range(len(d)):
        nb = [j for j in range(max(0, i - k), min(len(d), i + k + 1)) if j != i]
        pred[i] = np.average(d[nb], weights=w[nb])
    mean = np.average(d, weights=w)
    return 1.0 - np.sum(w * (d - pred) ** 2) / np.sum(w * (d - mean) ** 2), pred


@pytest.mark.parametrize("family", list(G.ALL_FAMILIES))
def test_each_family_is_in_the_recording_and_follows_its_variable(family, cases, arm_set):
    """The nominal plant's residual, read back through the plant's own named physics (a joint
    offset or a link length as the probe), is several times the noise and follows the truth's
    variable: neighbours in that variable predict it, neighbours in a shuffled copy do not."""
    case = cases[family]
    arm = arm_set[case.arm_name]
    n = len(arm.links)
    header, data = _table(case.a.csv)
    col = {h: data[:, k] for k, h in enumerate(header)}
    q = np.radians(np.stack([col[f"q{j + 1}"] for j in range(n)], axis=1))
    plant = Plant(arm)
    st = plant.solve(q, col["payload"])
    where = G.ALL_FAMILIES[family][0]
    if where == "gauge":
        i, g = case.place["link"] - 1, case.place["gauge"] - 1
        d = col[f"eps{i + 1}_{g + 1}"] - st.strains[:, i, g] * 1e6
        w = np.ones_like(d)
        noise, at_tool = G.NOISE_STRAIN_UE, np.ones_like(d)
    else:
        probe = ("joint_offset", {"joint": case.place["joint"]}) if where == "joint" else \
            ("link_length", {"link": case.place["link"]})
        h = 0.01
        moved = plant.with_physics(plant.physics.add_value(*probe, h)).solve(q, col["payload"])
        J = (moved.pose[:, :2] - st.pose[:, :2]) / h
        r = np.stack([col["x"] - st.pose[:, 0], col["y"] - st.pose[:, 1]], axis=1)
        w = np.sum(J * J, axis=1)
        d = np.sum(r * J, axis=1) / w            # the residual as a change of the probed quantity
        noise, at_tool = G.NOISE_POSE, np.sqrt(w)
    if case.variable is None:                     # a constant: its mean, in standard errors
        assert abs(np.mean(d)) > 3 * noise and abs(np.mean(d)) / (np.std(d) / np.sqrt(len(d))) > 10
        return
    var = {"sample": col["sample"], **{k: col[k] for k in case.columns},
           **{f"q{j + 1}": col[f"q{j + 1}"] for j in range(n)}, **{f"tau{j + 1}": st.tau[:, j] for j in range(n)}}
    qd = np.stack([col[f"q{j + 1}"] for j in range(n)], axis=1)       # rows in the order of `sample`
    var.update({f"phi{j + 1}": np.cumsum(qd, axis=1)[:, j] for j in range(n)})
    var.update({f"dir{j + 1}": history_directions(qd)[:, j] for j in range(n)})
    v = var[case.variable]
    r2, smooth = _smoother_r2(v, d, w)
    r2_shuffled, _ = _smoother_r2(np.random.default_rng(0).permutation(v), d, w)
    assert r2 > 0.1 and r2 > r2_shuffled + 0.25, (r2, r2_shuffled)
    o = np.argsort(v, kind="stable")
    assert np.max(np.abs(smooth) * at_tool[o]) > 2 * noise


def test_stlsq_recovers_a_sparse_truth():
    """The anchor on a dictionary with a known answer: correlated columns, two true bases."""
    rng = np.random.default_rng(3)
    N, p = 300, 60
    theta = rng.normal(size=(N, p))
    theta[:, 1] = theta[:, 0] + 0.3 * rng.normal(size=N)          # a near-alias of the first
    c = np.zeros(p)
    c[[0, 17]] = [2.0, -1.0]
    r = -theta @ c + rng.normal(size=N)                              # r + Theta c ~ 0
    got = P.stlsq(theta, r)
    assert set(np.flatnonzero(got)) == {0, 17}
    assert got[[0, 17]] == pytest.approx([2.0, -1.0], abs=0.15)
    assert not np.any(P.stlsq(theta, rng.normal(size=N)))           # noise only: nothing


class _Basis:
    """A stub of the search's dictionary basis: sin/cos of a harmonic of one joint's angle."""

    def __init__(self, joint, k, fn, variable):
        self.quantity, self.place, self.variables = "joint_angle", {"joint": joint}, (variable,)
        self.form = f"{fn}({k}*{variable}*pi/180)"

    def term_for(self, coef):
        return {"effect": "unnamed_term", **self.place, "quantity": self.quantity,
                "expression": f"{coef:.6g}*{self.form}"}


def test_sindy_anchor_on_a_stub_dictionary(arm_set, monkeypatch):
    """With a finite-difference dictionary of harmonics, the anchor finds a transmission error at
    its joint and the arm file it writes predicts the held-out recording."""
    from flexarm.diagnose.model import RecordingModel
    from flexarm.diagnose.recording import parse_recording
    case = next(c for c in (G.make_case(k, SEED, "transmission_error", arm_set=arm_set) for k in range(40))
                if "*q" in c.term["expression"] and c.term["expression"].split("*sin(")[1].startswith("1*"))
    arm = arm_set[case.arm_name]
    n = len(arm.links)
    rec = parse_recording(case.a.csv, arm, path="a.csv")

    def residual(a):
        m = RecordingModel(a, rec)
        return m.residuals(m.base)["xy"].ravel() / G.NOISE_POSE

    r0 = residual(arm)
    bases = [_Basis(j, k, fn, f"q{j}") for j in range(1, n + 1) for k in (1, 2) for fn in ("sin", "cos")]
    h = 0.01
    theta = np.stack([(residual(G.with_terms(arm, [b.term_for(h)])) - r0) / h for b in bases], axis=1)
    monkeypatch.setattr(P, "dictionary_of", lambda search: (theta, r0, bases))
    res = SimpleNamespace(search=SimpleNamespace(final=SimpleNamespace(cands=[], values=[])))
    out = P.sindy_anchor(arm, res, case, "stub.yaml")
    assert out["localised"], out
    nominal = P.pose_rms_on_b(arm, case) / G.NOISE_POSE
    assert out["held_out_ratio"] < min(P.HELD_OUT_RATIO, nominal)


def test_small_open_prove_gives_the_table():
    cases = P.plan(1, 2)
    assert [c[1] for c in cases] == [*G.FAMILIES, None, None, *G.ROUND_TWO, *G.KINDS]
    assert [c[2] for c in cases[len(G.FAMILIES):][:2]] == [True, False]
    # issue 22's families come after the nulls: the cases before them are those of before
    assert [c[0] for c in cases[:len(G.FAMILIES) + 2]] == list(range(len(G.FAMILIES) + 2))
    assert P.plan(1, 2, ["hysteresis"]) == [c for c in cases if c[1] in (None, "hysteresis")]
    from flexarm.diagnose.proofs.prove import run_all
    results = run_all(2027, cases, 2, False, 1.0, P.run_case)
    summary = P.summarise(results)
    json.dumps(summary)
    json.dumps(results)
    tot = summary["total"]
    assert set(summary["per_family"]) == set(G.PLANNED)
    assert tot["cases"] == len(G.PLANNED) and (tot["nulls_declared"], tot["nulls_undeclared"]) == (1, 1)
    for r in results:
        assert {"detected", "held_out_ratio", "nominal_ratio", "false_alarm", "sindy", "operon"} <= set(r)
        assert r["held_out_ratio"] > 0 and (r["family"] is None) == ("localised" not in r)
    text = P.table(summary)
    for line in ("detected (not called explained", "localised (right place", "held-out pose RMS within 1.5x",
                 "false alarms on nulls with a noise line", "false alarms on nulls without a noise line",
                 "SINDy", "Operon anchor"):
        assert line in text
    from flexarm.diagnose.proofs.anchor_operon import available
    assert ("the diagnosis ahead of both anchors in total" in text) == available()
    assert all(f in text for f in G.PLANNED) and text.splitlines()[-1] in ("ACCEPTED", "NOT ACCEPTED")


def test_open_prove_bad_arguments_exit_2():
    out = cli(["prove", "--open-world", "--per-family", "-1"])
    assert out.returncode == 2 and "--per-family" in out.stderr and out.stdout == ""


G_NOISE = G.ENCODER_NOISE_DEG


def test_the_kinds_of_recording_are_what_they_say(arm_set, monkeypatch):
    """Issue 22's kinds (generate_open.VARIANTS), each drawing a physics family: two terms at two
    joints (both in the truth plant), a sparse recording A, no gauges, encoder noise (declared as
    q= when the case declares its noise)."""
    for k in range(4):
        two = G.make_case(900 + k, SEED, "two_terms", arm_set=arm_set)
        (p1, v1, t1), (p2, v2, t2) = two.truths
        assert p1["joint"] != p2["joint"] and t1["effect"] != t2["effect"] and two.physics == t1["effect"]
        assert two.terms == [t1, t2] and {v1, v2} <= set(_variables_in(t1) | _variables_in(t2))
        sparse = G.make_case(910 + k, SEED, "sparse", arm_set=arm_set)
        assert G.SPARSE_POSES[0] <= sparse.a.n_poses < G.SPARSE_POSES[1] and sparse.b.n_poses >= 40
        bare = G.make_case(920 + k, SEED, "pose_only", arm_set=arm_set)
        assert not bare.strains and "eps1_1" not in bare.a.csv.splitlines()[1 + ("# noise" in bare.a.csv)]
        noisy = G.make_case(930 + k, SEED, "encoder_noise", declared=True, arm_set=arm_set)
        assert f"q={G.ENCODER_NOISE_DEG:g}" in noisy.a.csv.splitlines()[1]
    # the jitter is there: the same case without it records the same commanded angles, which
    # differ from the jittered ones by about ENCODER_NOISE_DEG (plus the 0.01 deg quantisation)
    def angles(case):
        rows = [r.split(",") for r in case.a.csv.splitlines() if r and not r.startswith("#")]
        cols = [k for k, name in enumerate(rows[0]) if name.startswith("q")]
        return np.array([[float(r[k]) for k in cols] for r in rows[1:]])
    jittered = angles(G.make_case(930, SEED, "encoder_noise", declared=True, arm_set=arm_set))
    monkeypatch.setattr(G, "ENCODER_NOISE_DEG", 0.0)
    still = angles(G.make_case(930, SEED, "encoder_noise", declared=True, arm_set=arm_set))
    assert jittered.shape == still.shape
    assert 0.6 * G_NOISE < np.std(jittered - still) < 2.0 * G_NOISE


def _variables_in(term):
    import re
    return set(re.findall(r"[a-z]+[0-9]*", term["expression"]))


def test_the_gross_errors_kind_marks_the_rows_it_corrupts(arm_set, monkeypatch):
    """generate_open's gross_errors kind: its A differs from the same case without the errors
    (drawn after A's noise, so every other draw of A is the same) exactly on the lines it names,
    by GROSS_SIZE times the noise or more there."""
    for k in range(3):
        hurt = G.make_case(940 + k, SEED, "gross_errors", arm_set=arm_set)
        with monkeypatch.context() as m:
            m.setattr(G, "GROSS_ROWS", 0)
            clean = G.make_case(940 + k, SEED, "gross_errors", arm_set=arm_set)
        assert len(hurt.a.gross_lines) == G.GROSS_ROWS and clean.a.gross_lines == ()
        a, b = hurt.a.csv.splitlines(), clean.a.csv.splitlines()
        assert len(a) == len(b)
        differ = [i + 1 for i, (x, y) in enumerate(zip(a, b)) if x != y]
        assert differ == list(hurt.a.gross_lines)
