"""What several test files share, in one place: a test takes a shared reference or helper from
here, never from another test file (tests/test_layout.py checks it).

The repository's places; generated modules of random arms and an independent rigid IK (the
kinematics, codegen and C tests); what a module imports, read from its source (the layout and
boundary tests); a plant-made recording of feng3 (the diagnosis tests); URDF chains of Table IX
(the URDF tests); the committed derived folders.
"""
from __future__ import annotations

import ast
import importlib.util
import itertools
import math
import pathlib
import subprocess
import sys
from pathlib import Path

import numpy as np

from flexarm import data
from flexarm.derive import codegen
from tests import cli_fork

REPO = Path(__file__).resolve().parents[1]
FENG3 = REPO / "arms" / "feng3.yaml"
URDFS = Path(__file__).resolve().parent / "urdf"          # the URDF files of the shape tests
# every committed generated folder whose arm file is in arms/ (feng2, feng3 and any added later)
DERIVED = sorted(d.name for d in (REPO / "generated").iterdir()
                 if d.is_dir() and (REPO / "arms" / f"{d.name}.yaml").exists())
# a hard EI(l) profile: the beam tests' and the progress test's
HARD = "1e6*(2 + sin(l)*exp(sin(l)))"
# the card's folders and their import names (ADR 0001); tests/test_layout.py, tests/test_wheel.py
MAPPED = {"flexarm": "flexarm", "arms": "flexarm.arms", "derive": "flexarm.derive",
          "generated": "flexarm.generated", "runtime": "flexarm.runtime", "sim": "flexarm.sim",
          "diagnose": "flexarm.diagnose"}
COMMITTED = ("feng2", "feng3")
REDUNDANT = ("chain4", "chain6")     # the committed 4- and 6-link test arms (arms/chain*.yaml)
SPECIAL = (0.0, np.pi / 2, -np.pi / 2, np.pi)     # the special angles of IKFast-style checks
ROUNDTRIP_TOL = 1e-9
N_REDUNDANT = 10_000
CHAIN_D, CHAIN_T = 0.02, 0.001      # the deflections per link


def generate(tmp: Path, name: str, lengths) -> Path:
    """Render every target for an arm known by its lengths into tmp/name; returns the folder."""
    mod = codegen.kinematics_module(name, lengths, header=f"test arm {name}")
    out = Path(tmp) / name
    codegen.write(out, codegen.render_all(mod))
    return out


def import_file(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    m = importlib.util.module_from_spec(spec)
    sys.modules[name] = m
    spec.loader.exec_module(m)
    return m


def committed_kinematics(name: str):
    return importlib.import_module(f"flexarm.generated.{name}.kinematics")


def wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


def _numpy_rounds_as_libm() -> bool:
    # The generated C calls the C library's sin, cos and atan2, the generated Python numpy's.
    # NumPy dispatches some float64 functions to its own SIMD code where the CPU has it: on an
    # AVX-512 machine (2026-12-24) its arctan2 was one ulp from glibc's in 7 % of inputs, while
    # sin and cos agreed; IK's atan2 and Newton steps carry such a difference to the last bits.
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 3, 2048), rng.normal(0, 3, 2048)
    probes = ((np.sin(a), map(math.sin, a)), (np.cos(a), map(math.cos, a)),
              (np.arctan2(a, b), map(math.atan2, a, b)))
    return all(np.array_equal(got, np.fromiter(ref, float)) for got, ref in probes)


# C and Python agree bit for bit where numpy rounds as the C library does; elsewhere within
# C_AGREE (relative to max(1, |value|)), the nominal arms' bound (tests/test_generated_c.py)
NUMPY_ROUNDS_AS_LIBM = _numpy_rounds_as_libm()
C_AGREE = 1e-12


def c_agrees(c, py) -> bool:
    """Whether a double C result is the Python one: the same bits where numpy rounds as the C
    library does (NUMPY_ROUNDS_AS_LIBM), else within C_AGREE."""
    c, py = np.asarray(c, float), np.asarray(py, float)
    if NUMPY_ROUNDS_AS_LIBM:
        return bool(np.array_equal(c, py))
    return bool(c.shape == py.shape and np.all(np.abs(c - py) <= C_AGREE * np.maximum(1, np.abs(py))))


def rigid_ik(pose, lengths, elbow_up_sign):
    """Textbook rigid IK (law of cosines), independent of the derivation: sign +1 gives q2 >= 0."""
    pose = np.asarray(pose, dtype=float)
    L = lengths
    x, y = pose[..., 0], pose[..., 1]
    if len(L) == 3:
        phi = pose[..., 2]
        x, y = x - L[2] * np.cos(phi), y - L[2] * np.sin(phi)
    c2 = (x**2 + y**2 - L[0]**2 - L[1]**2) / (2 * L[0] * L[1])
    q2 = elbow_up_sign * np.arccos(np.clip(c2, -1, 1))
    q1 = np.arctan2(y, x) - np.arctan2(L[1] * np.sin(q2), L[0] + L[1] * np.cos(q2))
    qs = [wrap(q1), q2]
    if len(L) == 3:
        qs.append(wrap(pose[..., 2] - q1 - q2))
    return np.stack(qs, axis=-1)


def ik_args(kin, x, y, phi):
    return (x, y) if kin.N_LINKS <= 2 else (x, y, phi)


def pose_error(kin, q, D, T, x, y, phi):
    """Max over x, y (and phi, wrapped, for 3 links) of |fk(q) - target|."""
    x2, y2, p2 = kin.fk(q, D, T)
    err = np.maximum(np.abs(x2 - x), np.abs(y2 - y))
    if kin.N_LINKS >= 3:
        err = np.maximum(err, np.abs(wrap(p2 - phi)))
    return err


def redundant_seeds(q, rng):
    """Seed kinds of the rates: random in +-180 deg, far (every joint half a turn off the
    sampled one), the default (None: zeros), and the sampled joints themselves."""
    return {"random": rng.uniform(-np.pi, np.pi, q.shape), "far": wrap(q + np.pi),
            "default": None, "own": q}


def chain_targets(kin, rng, m=N_REDUNDANT):
    """Reachable targets: fk of random joints in +-150 deg, of every special-angle combination
    (0, +-90, 180 deg), and of stretched wrists (links 1..n-1 in one line: the workspace
    boundary), with the issue's deflections and random ones."""
    n = kin.N_LINKS
    q = rng.uniform(-np.deg2rad(150), np.deg2rad(150), (m, n))
    sq = np.array(list(itertools.product(SPECIAL, repeat=n)))
    edge = np.zeros((200, n))
    edge[:, 0] = rng.uniform(-np.pi, np.pi, 200)
    edge[:, -1] = rng.uniform(-np.pi, np.pi, 200)
    q = np.concatenate([q, sq, edge])
    D = np.full(q.shape, CHAIN_D)
    T = np.full(q.shape, CHAIN_T)
    # the stretched rows: joints 2..n-1 undo the tip rotations and the D offsets (straight line)
    k = len(q) - len(edge)
    L = np.asarray(kin.LENGTHS)
    gam = np.arctan2(-D[0], L)                   # angle of each tip vector (L, -D)
    for i in range(1, n - 1):
        q[k:, i] = T[0, i - 1] + gam[i - 1] - gam[i]
    x, y, phi = kin.fk(q, D, T)
    return q, D, T, (x, y, phi), slice(k, None)


# --------------------------------------------------------------------------- imports, from the source


def imported_names(path) -> set:
    """Every module a file imports, and `module.name` for each name taken from a module."""
    tree = ast.parse(open(path, encoding="utf-8").read())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m}


# --------------------------------------------------------------------------- a recording of feng3 by the plant

def feng3_recording(truth_arm, seed, N=80, strains=False, declared=False, temperature=None):
    """A recording made by the plant with the truth's physics, noise 0.005 in / 0.02 deg / 2 ue."""
    from flexarm.sim.plant import Plant
    rng = np.random.default_rng(seed)
    qd = rng.uniform([-20, -150, -90], [110, -15, 90], size=(N, 3))
    pay = rng.choice([0.0, 5.0, 10.0, 15.0], size=N)
    temp = 18 + 14 * rng.random(N) if temperature is None else temperature(rng, N)
    st = Plant(truth_arm).solve(np.radians(qd), pay, {"sample": np.arange(1.0, N + 1), "temperature": temp})
    head = ["sample", "q1", "q2", "q3"] + ([f"eps{i}_{g}" for i in (1, 2, 3) for g in (1, 2)] if strains else [])
    head += ["payload", "temperature", "x", "y", "phi"]
    rows = (["# noise: x=0.005, y=0.005, phi=0.02, eps=2.0"] if declared else []) + [",".join(head)]
    for k in range(N):
        e = list((st.strains[k].ravel() + rng.normal(0, 2e-6, 6)) * 1e6) if strains else []
        vals = [k + 1, *np.round(qd[k] / 0.01) * 0.01, *e, pay[k], temp[k],
                st.pose[k, 0] + rng.normal(0, 0.005), st.pose[k, 1] + rng.normal(0, 0.005),
                np.degrees(st.pose[k, 2]) + rng.normal(0, 0.02)]
        rows.append(",".join(f"{v:.5f}" for v in vals))
    return "\n".join(rows) + "\n"


# --------------------------------------------------------------------------- URDF chains (Table IX)

IN = 0.0254                          # m
LB = 0.45359237                      # kg of a pound (1 lbf is its weight at 9.80665 m/s^2)
TABLE_IX = (30.0, 20.0, 5.0)         # in; solid aluminium rods, radius 0.5 in
DENSITY = 0.0975                     # lbf/in^3
FENG3_EI = 10e6 * math.pi * 0.5**4 / 4


def chain_urdf(links, *, tool=True, name="table_ix", extra=""):
    """A serial chain: links = [dict(joint=..., type=, origin=(xyz), rpy=, axis=, mass=, com=)]."""
    parts = [f'<?xml version="1.0"?>\n<robot name="{name}">', '  <link name="world"/>',
             '  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/>'
             '<origin xyz="0 0 0.3"/></joint>', '  <link name="base"/>']
    parent = "base"
    for k in links:
        child = k.get("child", f"l_{k['joint']}")
        xyz = " ".join(repr(float(v)) for v in k.get("origin", (0, 0, 0)))
        rpy = " ".join(repr(float(v)) for v in k.get("rpy", (0, 0, 0)))
        axis = " ".join(repr(float(v)) for v in k.get("axis", (0, 1, 0)))
        parts.append(f'  <joint name="{k["joint"]}" type="{k.get("type", "revolute")}">'
                     f'<parent link="{parent}"/><child link="{child}"/>'
                     f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
                     '<limit lower="-3.1" upper="3.1" effort="100" velocity="1"/></joint>')
        com = " ".join(repr(float(v)) for v in k.get("com", (0, 0, 0)))
        inertial = ("" if "mass" not in k else
                    f'<inertial><origin xyz="{com}"/><mass value="{k["mass"]!r}"/>'
                    '<inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>')
        parts.append(f'  <link name="{child}">{inertial}</link>')
        parent = child
    if tool:
        xyz = " ".join(repr(float(v)) for v in tool) if isinstance(tool, tuple) else f"{links[-1]['length']!r} 0 0"
        parts.append(f'  <joint name="tool_joint" type="fixed"><parent link="{parent}"/>'
                     f'<child link="tool0"/><origin xyz="{xyz}"/></joint>')
        parts.append('  <link name="tool0"/>')
    parts.append(extra)
    parts.append("</robot>\n")
    return "\n".join(parts)


def table_ix_links():
    """Table IX's rods in URDF terms: each joint at the previous link's end, mass from the
    density and the volume, centre of mass at the middle (what a CAD export writes)."""
    out, prev = [], 0.0
    for i, L_in in enumerate(TABLE_IX, 1):
        L = L_in * IN
        mass_lb = DENSITY * math.pi * 0.5**2 * L_in          # lbf of weight = lb of mass
        out.append({"joint": f"joint{i}", "type": "revolute" if i < 3 else "continuous",
                    "origin": (prev, 0, 0), "mass": mass_lb * LB, "com": (L / 2, 0, 0), "length": L})
        prev = L
    return out


class CliResult:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def import_urdf_cli(capsys, *args):
    """`flexarm import-urdf ARGS` in this process (the command line's own main)."""
    from flexarm.cli import main
    capsys.readouterr()
    try:
        rc = main(["import-urdf", *map(str, args)])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return CliResult(rc, out, err)


# --------------------------------------------------------------------------- command lines, refusals (hostile input)
# Every refusal is checked the same way (`refused`): exit status 2, nothing on stdout, one line on
# stderr naming the file or the option, no traceback, no warning; `tree` compares a folder before
# and after (nothing written, nothing lost).

ALU = REPO / "arms" / "alu_bar.yaml"
FLEXARM = [sys.executable, "-m", "flexarm.cli"]
SPEC = pathlib.Path(data.__file__).parent / "spec_examples"
THESIS = pathlib.Path(data.__file__).parent / "thesis_tables"
ARM = SPEC / "example_joint_compliance.arm.yaml"
REC = SPEC / "example_joint_compliance.recording.csv"
GAUGES = "    gauges:\n      - {at: 5.0, offset: 0.25}\n      - {at: 15.0, offset: 0.25}\n"


def one_link(ei="3.0e4", length="20.0", gauges=GAUGES, name="t", extra=""):
    return f"name: {name}\nlinks:\n  - length: {length}\n    EI: {ei}\n{extra}{gauges}"


def cli(args, cwd=None, timeout=900, **kw):
    """`flexarm ARGS` in a new process (`python -m flexarm.cli`), forked from one that imported
    the heavy modules already (tests/cli_fork.py); `env=` runs a plain subprocess."""
    # The bound is a hang guard (CI must not stall), not a speed assertion.
    return cli_fork.run(args, cwd, timeout=timeout, **kw)


def messages(stderr: str) -> list[str]:
    """stderr without derive's progress lines."""
    return [s for s in stderr.splitlines() if not s.startswith("[derive")]


def clean(out):
    assert "Traceback" not in out.stderr, out.stderr
    assert "Warning" not in out.stderr and "Exception" not in out.stderr, out.stderr


def refused(out, *words):
    clean(out)
    assert out.returncode == 2, (out.returncode, out.stdout[-500:], out.stderr)
    assert out.stdout == ""
    msg = messages(out.stderr)
    assert len(msg) == 1, out.stderr
    for w in words:
        assert w.lower() in msg[0].lower(), msg[0]
    return msg[0]


def tree(folder: pathlib.Path) -> dict:
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p

def run_c_controller(tmp_path, source: str, flags=()):
    """`source` (a main() using feng3 and the C controller) compiled strictly and run."""
    c_dir, gen = REPO / "runtime" / "c", REPO / "generated" / "feng3"
    main, exe = tmp_path / "main.c", tmp_path / "a.out"
    main.write_text(source)
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", *flags, f"-I{c_dir}", f"-I{gen}",
                    str(main), str(c_dir / "controller.c"), str(gen / "feng3.c"), "-o", str(exe), "-lm"],
                   check=True, capture_output=True, text=True)
    return subprocess.run([str(exe)], capture_output=True, text=True)


# ------------------------------------------------------------------ plants for the controllers

def carried_plant(arm):
    """The plant with what the generated code of `arm` carries: its effects and its terms but
    those in `sample` (a drift: flexarm derive leaves it out)."""
    from flexarm.sim.plant import Plant
    carried = [t for t in arm.terms if "sample" not in t.variables]
    return Plant(arm, effects=list(arm.effects) + carried)


class HistoryArm:
    """The plant driven by commands, with the history the commands make (the side each joint
    came from: flexarm.conventions.history_directions on the commands), at `payload` and the
    recording `columns` (name -> value) its terms use."""

    def __init__(self, plant, q0, came_from, payload, columns=None):
        self.plant, self.q, self.d = plant, np.array(q0, float), np.array(came_from, float)
        self.payload, self.columns = payload, dict(columns or {})

    def variables(self):
        return {**self.columns, **{f"dir{j + 1}": self.d[j] for j in range(len(self.d))}}

    def sense(self, q):
        from flexarm.conventions import history_directions
        q = np.asarray(q, dtype=float)
        self.d = history_directions(np.stack([self.q, q]), initial=self.d)[1]
        self.q = q.copy()
        return q, self.plant.solve(q, self.payload, self.variables()).strains

