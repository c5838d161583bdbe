"""`make bench`: ns per call of the generated C next to CasADi's generated C, numpy and the floor.

    python bench/run.py --out build/bench.json [--quick] [--arms feng3 ...]

For each arm with generated C, one shared library (bench/driver.c + the arm's C + CasADi's C of
the same functions + the floor, all at -O2) is loaded into this process and timed with
clock_gettime over many calls on varying inputs; the numpy module is timed in the same process,
per point of one vectorised call. The floor is a C function making only the math-library calls
the generated function makes (read from the IR it was printed from, bench/mathcalls.py), chained as they are
in its data flow, with the arguments the generated code passes them on the same cases (recorded
by a copy of the C whose calls go through recorders), and called the way the generated function
is. `inline` is the same calls inside the timing loop (no call boundary), `floor||` those
without their dependencies. Each figure is the best of several repeats. Also timed: `flexarm
derive` per thesis arm (into a scratch folder),
and `flexarm diagnose` per recording when the diagnosis and recordings exist.

A measurement, not a test: nothing here asserts a speed.
"""
from __future__ import annotations

import argparse
import ctypes
import importlib
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(REPO))            # embedded/ (build tools, not installed)

from mathcalls import (arm_ir, floor_arguments, floor_c, floor_call_c, math_calls,  # noqa: E402
                       recorded_rows, recorder_c, recording_source, thesis_calls)

from flexarm.data import SPEC_EXAMPLES  # noqa: E402
from embedded.build import CONTROLLER, SECOND_ORDER_C, STRAIN, find_arms, sample_cases, tool  # noqa: E402

CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-Wall", "-Wextra")
D_PTR = ctypes.POINTER(ctypes.c_double)


def build_library(arm, out: Path) -> tuple[ctypes.CDLL, dict]:
    cc = tool("gcc")
    fns = arm_ir(arm.name, arm.lengths())
    calls = {f: math_calls(fns[f], f"{arm.name}_{f}") for f in ("fk", "ik")}
    floor = out / f"{arm.name}_floor.c"
    thesis = thesis_calls(arm.n)
    if thesis is not None:
        calls["ik_thesis"] = thesis
    floors = [floor_c(calls[f], f"bench_floor_{f}_{kind}", kind == "chained")
              for f in ("fk", "ik") for kind in ("chained", "independent")]
    # The thesis' own closed form (eqs. 4.15-4.17) as a second reference: the floor of the
    # formulas one would transcribe, against which the derived formulas' savings show.
    floors.append(floor_c(thesis or calls["ik"], "bench_floor_ik_thesis", True))
    # The same calls as a function of their own, called like the generated one.
    floors += [floor_call_c(calls[f], f"bench_floor_{f}_call", 3 if f == "fk" else arm.n)
               for f in ("fk", "ik")]
    floor.write_text("\n".join(floors))
    # A copy of the generated C whose math calls record their arguments (for the floors' rows).
    names = [f"{arm.name}_{f}{v}" for f in ("fk", "ik") for v in ("", "_f")]
    recording = out / f"{arm.name}_recording.c"
    recording.write_text(recording_source(arm.source, names))
    recorder = out / f"{arm.name}_recorder.c"
    recorder.write_text(recorder_c(arm.name, arm.n))
    casadi_c = arm.directory / f"{arm.name}_casadi.c"
    if not casadi_c.exists():
        raise SystemExit(f"bench: {casadi_c} missing (run `make derive-all`)")
    lib = out / f"lib{arm.name}_bench.so"
    cmd = [cc, *CFLAGS, *arm.defines(), str(HERE / "driver.c"), str(arm.source), str(casadi_c),
           str(CONTROLLER), str(SECOND_ORDER_C), str(floor), str(recording), str(recorder), "-o", str(lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(f"bench: building {lib.name} failed:\n{proc.stderr}")
    dll = ctypes.CDLL(str(lib))
    for name in ("bench_fk", "bench_casadi_fk", "bench_ik", "bench_casadi_ik", "bench_floor",
                 "bench_floor_call", "bench_ctl"):
        getattr(dll, name).restype = ctypes.c_double
    dll.bench_check_ik.restype = ctypes.c_int
    dll.bench_record_fk.restype = dll.bench_record_ik.restype = ctypes.c_long
    dll.bench_ctl_statuses.restype = ctypes.c_int
    if has_second_order(dll):
        dll.bench_so_ctl.restype = ctypes.c_double
        dll.bench_so_ctl_statuses.restype = ctypes.c_int
    return dll, calls


def has_second_order(dll) -> bool:
    """The arm has second-order link statics (its constants header's SO_NODES > 0)."""
    return hasattr(dll, "bench_so_ctl")


def cases(arm, m: int, seed: int = 6) -> dict:
    """m reachable cases (embedded.sample_cases) and, for each, the IK branch that gives back q."""
    c = sample_cases(arm, m, seed)
    x, y, phi = c["pose"].T
    mod = importlib.import_module(f"flexarm.generated.{arm.name}.kinematics")
    # a redundant arm's seeds: random in +-180 deg (none of them its solution), branch 0 (nearer)
    seeds = np.random.default_rng(seed + 2).uniform(-np.pi, np.pi, c["q"].shape)
    if mod.IK_METHOD != "closed-form":
        branch = np.zeros(m, int)
        return {**c, "seed": seeds, "branch": branch.astype(np.int32), "branch_d": branch.astype(float)}
    q_plus = mod.ik_batch(*((x, y, phi) if arm.n >= 3 else (x, y)), c["D"], c["T"], 1)[0]
    back = np.abs(np.angle(np.exp(1j * (q_plus[..., -1] - c["q"][..., -1])))) < 1e-6
    branch = np.where(back, 1, -1)
    return {**c, "seed": seeds, "branch": branch.astype(np.int32), "branch_d": branch.astype(float)}


def floor_rows(calls, c: dict) -> np.ndarray:
    """Arguments of the floor's calls in the ranges the real ones see: angles for sin/cos,
    coordinate pairs for atan2, squared radii for sqrt (taken from the cases, so they vary)."""
    m = len(c["q"])
    angles = np.concatenate([c["q"], c["pose"][:, 2:]], axis=1)
    cols = []
    for j, nd in enumerate(calls.nodes):
        if nd.fn in ("sincos", "sin", "cos", "tan"):
            cols.append(angles[:, j % angles.shape[1]])
        elif nd.fn == "atan2":
            cols += [c["pose"][:, 1] + c["D"][:, 0], c["pose"][:, 0] - c["D"][:, -1]]
        elif nd.fn == "sqrt":
            cols.append(c["pose"][:, 0] ** 2 + c["pose"][:, 1] ** 2)
        else:
            cols += [np.abs(c["pose"][:, 0]) + 1.0] * (2 if nd.fn in ("pow", "hypot") else 1)
    rows = np.stack(cols, axis=1) if cols else np.zeros((m, 1))
    assert rows.shape[1] == max(floor_arguments(calls), 1)
    return np.ascontiguousarray(rows)


def controller_inputs(arm, c: dict, seed: int = 8) -> dict:
    """Measured angles near the cases' joint angles and gauge-sized strains: with the target the
    case's pose, every step is outside the tolerance and solves the IK."""
    rng = np.random.default_rng(seed)
    return {"target": c["pose"], "q_meas": np.ascontiguousarray(c["q"] + rng.uniform(-0.01, 0.01, c["q"].shape)),
            "strains": np.ascontiguousarray(rng.uniform(-STRAIN, STRAIN, (len(c["q"]), 2 * arm.n))),
            "branch": np.ascontiguousarray(np.where(c["q"][:, min(1, arm.n - 1)] >= 0, 1, -1).astype(np.int32))}


def _p(a):
    return a.ctypes.data_as(D_PTR)


def best(fn, repeats: int) -> float:
    fn()                                   # warm caches, resolve symbols
    return min(fn() for _ in range(repeats))


def interleaved(fns: dict, repeats: int) -> dict:
    """Best of `repeats` for each timer, taking turns, so that a change of machine load (other
    jobs on a shared host) hits every figure alike and the ratios stay fair."""
    for fn in fns.values():
        fn()
    out = {k: math.inf for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            out[k] = min(out[k], fn())
    return out


def recorded_arguments(dll, f: str, calls, c: dict):
    """The floor's argument rows from the generated code's own calls on the cases (the recording
    copy of the C): library calls cost what their arguments make them cost (atan2's branches
    differ by quadrant and ratio), so the floor calls with those. None if they do not match."""
    m = len(c["q"])
    cap = m * (2 * len(calls.nodes) + 16)     # sin and cos of one node are two calls
    fn = np.zeros(cap, dtype=np.int32)
    args = np.zeros(2 * cap)
    count = np.zeros(m, dtype=np.int64)
    ip = ctypes.POINTER(ctypes.c_int)
    lp = ctypes.POINTER(ctypes.c_long)
    if f == "fk":
        n = dll.bench_record_fk(_p(np.ascontiguousarray(c["q"])), _p(np.ascontiguousarray(c["D"])),
                                _p(np.ascontiguousarray(c["T"])), m, fn.ctypes.data_as(ip), _p(args),
                                cap, count.ctypes.data_as(lp))
    else:
        n = dll.bench_record_ik(_p(np.ascontiguousarray(c["pose"])), _p(np.ascontiguousarray(c["D"])),
                                _p(np.ascontiguousarray(c["T"])),
                                np.ascontiguousarray(c["branch"]).ctypes.data_as(ip), m,
                                fn.ctypes.data_as(ip), _p(args), cap, count.ctypes.data_as(lp))
    if n > cap:
        return None
    return recorded_rows(calls, fn[:n], args[:2 * n].reshape(-1, 2), count)


def time_c(dll, calls, c: dict, ctl: dict, reps: int, repeats: int) -> dict:
    m = len(c["q"])
    q, D, T, pose, sd = (np.ascontiguousarray(c[k]) for k in ("q", "D", "T", "pose", "seed"))
    br, brd = np.ascontiguousarray(c["branch"]), np.ascontiguousarray(c["branch_d"])
    br_p = br.ctypes.data_as(ctypes.POINTER(ctypes.c_int))
    floors = {f: floor_rows(calls[f], c) for f in calls}
    source = {}
    for f in ("fk", "ik"):
        rows = recorded_arguments(dll, f, calls[f], c)
        source[f] = "prepared ranges (the recorded calls did not match the call graph)"
        if rows is not None:
            floors[f], source[f] = rows, "the generated code's own, recorded on the cases"
    M, R = ctypes.c_long(m), ctypes.c_long(reps)
    width = {f: ctypes.c_long(floors[f].shape[1]) for f in ("fk", "ik")}
    ctl_br = ctl["branch"].ctypes.data_as(ctypes.POINTER(ctypes.c_int))

    t = interleaved({
        ("fk", "generated_c"): lambda: dll.bench_fk(_p(q), _p(D), _p(T), M, R),
        ("fk", "casadi_c"): lambda: dll.bench_casadi_fk(_p(q), _p(D), _p(T), M, R),
        ("fk", "floor_inline"): lambda: dll.bench_floor(0, _p(floors["fk"]), M, R),
        ("fk", "floor_independent"): lambda: dll.bench_floor(2, _p(floors["fk"]), M, R),
        ("fk", "floor"): lambda: dll.bench_floor_call(0, _p(floors["fk"]), width["fk"], M, R),
        ("ik", "generated_c"): lambda: dll.bench_ik(_p(pose), _p(D), _p(T), br_p, _p(sd), M, R),
        ("ik", "casadi_c"): lambda: dll.bench_casadi_ik(_p(pose), _p(D), _p(T), _p(brd), _p(sd), M, R),
        ("ik", "floor_inline"): lambda: dll.bench_floor(1, _p(floors["ik"]), M, R),
        ("ik", "floor_independent"): lambda: dll.bench_floor(3, _p(floors["ik"]), M, R),
        ("ik", "floor"): lambda: dll.bench_floor_call(1, _p(floors["ik"]), width["ik"], M, R),
        **({("ik", "floor_thesis"): lambda: dll.bench_floor(4, _p(floors["ik_thesis"]), M, R)}
           if "ik_thesis" in floors else {}),
        ("controller_step", ""): lambda: dll.bench_ctl(_p(ctl["target"]), _p(ctl["q_meas"]),
                                                       _p(ctl["strains"]), ctl_br, M, R),
        **({("controller_step_second_order", ""): lambda: dll.bench_so_ctl(
            _p(ctl["target"]), _p(ctl["q_meas"]), _p(ctl["strains"]), ctl_br, M, R)}
           if has_second_order(dll) else {}),
    }, repeats)
    out = {"fk": {}, "ik": {}, "floor_arguments": source}
    for (fn, what), v in t.items():
        if what:
            out[fn][what] = v
        else:
            out[fn] = v
    return out


def check_controller(dll, ctl: dict) -> dict:
    """Statuses of the timed controller steps: all must be MOVE (1), i.e. each one ran the IK."""
    m = len(ctl["target"])
    st = np.zeros(m, dtype=np.int32)
    rc = dll.bench_ctl_statuses(_p(ctl["target"]), _p(ctl["q_meas"]), _p(ctl["strains"]),
                                ctl["branch"].ctypes.data_as(ctypes.POINTER(ctypes.c_int)), m,
                                st.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
    if rc or np.any(st != 1):
        raise SystemExit(f"bench: controller steps did not all solve the IK: statuses {np.unique(st)}")
    out = {"statuses": "all MOVE (IK solved)", "steps": m}
    if has_second_order(dll):
        passes = np.zeros(m, dtype=np.int32)
        ip = ctypes.POINTER(ctypes.c_int)
        rc = dll.bench_so_ctl_statuses(_p(ctl["target"]), _p(ctl["q_meas"]), _p(ctl["strains"]),
                                       ctl["branch"].ctypes.data_as(ip), m, st.ctypes.data_as(ip),
                                       passes.ctypes.data_as(ip))
        if rc or np.any(st != 1):
            raise SystemExit(f"bench: second-order controller steps did not all solve the IK: statuses {np.unique(st)}")
        out["second_order"] = {"statuses": "all MOVE (IK solved)", "passes_mean": float(np.mean(passes)),
                               "passes_max": int(np.max(passes))}
    return out


def check_agreement(dll, c: dict) -> float:
    """Largest |q_generated - q_casadi| over the cases: both must solve the same problem."""
    worst = 0.0
    n = c["q"].shape[1]
    for i in range(len(c["q"])):
        qa, qb = np.array(c["seed"][i]), np.zeros(n)
        st = dll.bench_check_ik(_p(np.ascontiguousarray(c["pose"][i])), _p(np.ascontiguousarray(c["D"][i])),
                                _p(np.ascontiguousarray(c["T"][i])), int(c["branch"][i]), _p(qa), _p(qb))
        if st:
            raise SystemExit(f"bench: case {i} not solved by both IKs")
        worst = max(worst, float(np.max(np.abs(qa - qb))))
    return worst


def time_numpy(arm, points: int, repeats: int) -> dict:
    mod = importlib.import_module(f"flexarm.generated.{arm.name}.kinematics")
    c = cases(arm, points, seed=7)
    x, y, phi = c["pose"].T
    pose_args = (x, y, phi) if arm.n >= 3 else (x, y)

    def run(fn):                           # CPU time of this thread, as the C timers
        t0 = time.thread_time_ns()
        fn()
        return (time.thread_time_ns() - t0) / points
    return {"fk": best(lambda: run(lambda: mod.fk(c["q"], c["D"], c["T"])), repeats),
            "ik": best(lambda: run(lambda: mod.ik(*pose_args, c["D"], c["T"], c["branch"])
                                   if mod.IK_METHOD == "closed-form"
                                   else mod.ik(*pose_args, c["D"], c["T"], c["seed"], c["branch"])),
                       repeats)}


def time_derive(names) -> dict:
    """Wall time of `flexarm derive arms/<name>.yaml` (a fresh process, as `make derive` runs it),
    writing into a scratch folder so the committed generated/ stays untouched."""
    out = {}
    for name in names:
        arm_file = REPO / "arms" / f"{name}.yaml"
        if not arm_file.exists():
            continue
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "flexarm.cli", "derive", str(arm_file),
                                   "--out", tmp], capture_output=True, text=True, cwd=REPO)
            dt = time.perf_counter() - t0
        out[name] = round(dt, 3) if proc.returncode == 0 else f"failed: {proc.stderr.strip()[-300:]}"
    return out


def time_plant_statics(points: int, repeats: int) -> dict:
    """The plant's equilibrium on feng3 for a batch of poses: second-order against linear, taking
    turns in this process (ms per batch; the ratio is the figure)."""
    from flexarm.derive.armfile import load_arm
    from flexarm.sim.plant import Plant
    lin = Plant(load_arm(REPO / "arms" / "feng3.yaml"))
    so = lin.with_statics("second-order")
    rng = np.random.default_rng(9)
    q, pay = rng.uniform(-2.0, 2.0, (points, 3)), rng.uniform(0.0, 20.0, points)

    def run(plant):
        def fn():
            t0 = time.perf_counter()
            plant.solve(q, pay)
            return (time.perf_counter() - t0) * 1e3
        return fn
    t = interleaved({"linear": run(lin), "second-order": run(so)}, repeats)
    return {"poses": points, "ms": t, "ratio": t["second-order"] / t["linear"]}


RECORDING_DIRS = (REPO / "sim" / "data", REPO / "tests" / "data", SPEC_EXAMPLES)


def recordings(dirs=RECORDING_DIRS) -> list[tuple[Path, Path]]:
    """(arm file, recording) pairs named NAME.arm.yaml + NAME.recording.csv in one folder."""
    pairs = []
    for d in dirs:
        for rec in sorted(Path(d).glob("*.recording.csv")):
            arm = rec.with_name(rec.name.replace(".recording.csv", ".arm.yaml"))
            if arm.exists():
                pairs.append((arm, rec))
    return pairs


def time_diagnose(limit: int) -> dict:
    """Wall time of `flexarm diagnose ARM RECORDING` (a fresh process) per recording found."""
    pairs = recordings()[:limit]
    if not pairs:
        return {"skipped": "no NAME.arm.yaml + NAME.recording.csv pairs in " +
                ", ".join(str(d) for d in RECORDING_DIRS)}
    out = {}
    for arm, rec in pairs:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "flexarm.cli", "diagnose", str(arm), str(rec)],
                              capture_output=True, text=True, cwd=REPO)
        dt = time.perf_counter() - t0
        out[rec.name] = (round(dt, 3) if proc.returncode == 0
                         else f"failed ({proc.returncode}): {proc.stderr.strip()[-300:]}")
    return out


def open_world_recording(out: Path, N: int = 100) -> tuple[Path, Path]:
    """A 100-pose feng3 recording with a transmission error outside the vocabulary (made by the
    plant with the error as a term), for the open search's time in a fresh process."""
    import numpy as np
    from flexarm.derive.armfile import loads_arm
    from flexarm.sim.plant import Plant
    base = (REPO / "arms" / "feng3.yaml").read_text()
    truth = loads_arm(base + 'effects:\n  - {effect: te, joint: 2, quantity: joint_angle, '
                             'expression: "0.3*sin(3*q2*pi/180 + 0.4)"}\n', "bench truth")
    rng = np.random.default_rng(11)
    qd = rng.uniform([-20, -150, -90], [110, -15, 90], size=(N, 3))
    pay = rng.choice([0.0, 5.0, 10.0, 15.0], size=N)
    st = Plant(truth).solve(np.radians(qd), pay)
    rows = ["# noise: x=0.005, y=0.005, phi=0.02, eps=2.0",
            "sample,q1,q2,q3," + ",".join(f"eps{i}_{g}" for i in (1, 2, 3) for g in (1, 2)) + ",payload,x,y,phi"]
    for k in range(N):
        e = (st.strains[k].ravel() + rng.normal(0, 2e-6, 6)) * 1e6
        vals = [k + 1, *np.round(qd[k], 2), *e, pay[k], st.pose[k, 0] + rng.normal(0, 0.005),
                st.pose[k, 1] + rng.normal(0, 0.005), np.degrees(st.pose[k, 2]) + rng.normal(0, 0.02)]
        rows.append(",".join(f"{v:.5f}" for v in vals))
    out.mkdir(parents=True, exist_ok=True)
    rec = out / "open_world_100.recording.csv"
    rec.write_text("\n".join(rows) + "\n")
    return REPO / "arms" / "feng3.yaml", rec


def time_open_world(out: Path, repeats: int = 3) -> dict:
    """Wall time of `flexarm diagnose` (fresh process) on a 100-pose recording whose mismatch is
    outside the vocabulary, so the open search runs; best of `repeats`, and whether it found the term."""
    import resource
    arm, rec = open_world_recording(out)
    best, cpu, found = None, None, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.run([sys.executable, "-m", "flexarm.cli", "diagnose", str(arm), str(rec), "--json"],
                              capture_output=True, text=True, cwd=REPO)
        dt = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            return {"failed": proc.stderr.strip()[-300:]}
        best = dt if best is None else min(best, dt)
        c = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        cpu = c if cpu is None else min(cpu, c)
        found = [f["effect"] for f in json.loads(proc.stdout)["findings"]]
    # CPU time beside wall time: on a shared machine the wall time also counts the others' jobs.
    return {"seconds": round(best, 3), "cpu_seconds": round(cpu, 3), "findings": found, "limit_s": 3.0}


def time_startup(out: Path, repeats: int = 5) -> dict:
    """Median wall and CPU seconds of a fresh `flexarm` process (issue 23: --help and a bad-input
    error under 0.5 s, simulate under 1.5 s on a quiet machine), beside `python -c "import numpy"`
    as the reference of this machine's speed at the time."""
    import resource
    out = out.resolve()                    # the runs' working folder: paths must not be relative to it
    arm, rec100 = open_world_recording(out)
    lines = rec100.read_text().splitlines()
    rec8 = out / "eight.recording.csv"
    rec8.write_text("\n".join(lines[:10]) + "\n")          # noise line, header, 8 poses
    cli = [sys.executable, "-m", "flexarm.cli"]
    runs = {"python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
            "flexarm --help": cli + ["--help"],
            "flexarm zconstants /nonexistent.yaml": cli + ["zconstants", "/nonexistent.yaml"],
            "flexarm import-urdf /nonexistent.urdf": cli + ["import-urdf", "/nonexistent.urdf"],
            "flexarm simulate feng3 --target 40 20 0": cli + ["simulate", "feng3", "--target", "40", "20", "0"],
            "flexarm diagnose feng3 (8 poses)": cli + ["diagnose", str(arm), str(rec8)],
            "flexarm diagnose feng3 (100 poses)": cli + ["diagnose", str(arm), str(rec100)]}
    res = {}
    for label, cmd in runs.items():
        wall, cpu = [], []
        for _ in range(repeats if "100 poses" not in label else 1):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=out)
            wall.append(time.perf_counter() - t0)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu.append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
        res[label] = {"seconds": round(float(np.median(wall)), 3), "cpu_seconds": round(float(np.median(cpu)), 3),
                      "exit": proc.returncode}
    ref = res["python -c 'import numpy'"]["seconds"]
    for r in res.values():
        r["ratio_to_numpy_import"] = round(r["seconds"] / ref, 2)
    return res


def print_table(name: str, r: dict):
    print(f"\n{name}: ns per call (best of {r['repeats']}; numpy per point of a {r['numpy_points']}-point call)")
    print(f"  {'function':16s} {'gen C':>7s} {'CasADi C':>9s} {'numpy':>7s} {'floor':>7s} {'inline':>7s} "
          f"{'floor||':>8s} {'gen/CasADi':>10s} {'gen/floor':>9s} {'gen/inline':>10s} {'gen/floor||':>11s}")
    for fn in ("fk", "ik"):
        t = r["c"][fn]
        print(f"  {fn:16s} {t['generated_c']:7.1f} {t['casadi_c']:9.1f} {r['numpy'][fn]:7.1f} "
              f"{t['floor']:7.1f} {t['floor_inline']:7.1f} {t['floor_independent']:8.1f} "
              f"{t['ratio_to_casadi']:10.2f} {t['ratio_to_floor']:9.2f} "
              f"{t['ratio_to_floor_inline']:10.2f} {t['ratio_to_floor_independent']:11.2f}")
    print(f"  {'controller step':16s} {r['c']['controller_step']:7.1f}   "
          "(reset to a new target, strains -> deflections -> FK -> error -> IK -> command)")
    if "controller_step_second_order" in r["c"]:
        so, check = r["c"]["controller_step_second_order"], r["controller_check"]["second_order"]
        print(f"  {'second-order step':16s} {so:7.1f}   ({so / r['c']['controller_step']:.1f} x the linear step, "
              f"same inputs: the link statics of every link, {check['passes_mean']:.1f} fixed-point passes "
              f"on average, up to {check['passes_max']})")
    for fn in ("fk", "ik"):
        print(f"  floor of {fn}: {r['calls'][fn]}")
    print("  floor: a function making only those calls, in the generated code's data flow, called like the"
          " generated one\n  (ns per call of each, one timing loop); inline: the same calls inside the"
          " timing loop; floor||: inline and\n  independent. Arguments of the calls:"
          f" {r['c']['floor_arguments']['ik']}")
    ik = r["c"]["ik"]
    if "floor_thesis" in ik:
        print(f"  floor of the thesis' closed form (eqs. 4.15-4.17: {r['calls']['ik_thesis']}): "
              f"{ik['floor_thesis']:.1f} ns; gen/that floor {ik['ratio_to_floor_thesis']:.2f}")
    print(f"  generated vs CasADi IK agree to {r['ik_agreement']:.2g} rad")


def time_effects(arm, build: Path, m: int, reps: int, repeats: int) -> dict:
    """ns per call of an arm's effects fk/ik (bench/effects.c) and of the nominal arm whose links
    it has (the arm file's name before `_`, e.g. feng3 for feng3_effects), in one library."""
    nominal = arm.name.split("_")[0]
    nom = REPO / "generated" / nominal
    lib = build / f"lib{arm.name}_effects_bench.so"
    subprocess.run([tool("gcc"), *CFLAGS, f"-DFX={arm.name}", f"-DFX_N={arm.n}", f"-DFX_IN={len(arm.inputs)}",
                    f"-DNOM={nominal}", str(HERE / "effects.c"), str(arm.source), str(nom / f"{nominal}.c"),
                    "-o", str(lib), "-lm"], check=True, capture_output=True, text=True)
    dll = ctypes.CDLL(str(lib))
    dll.fx_time.restype = ctypes.c_double
    c = {k: np.ascontiguousarray(v) for k, v in sample_cases(arm, m).items()}
    ins = np.ascontiguousarray(arm.input_values(np.random.default_rng(4), m))
    kin = arm.module()
    names = dict(zip(arm.inputs, ins.T))
    x, y, phi = kin.fk(c["q"], c["D"], c["T"], **names)
    pose = np.ascontiguousarray(np.stack([x, y, phi], axis=-1))
    br = np.ascontiguousarray(np.where(c["q"][:, 1] >= 0, 1, -1).astype(np.int32))
    ptr = lambda a: a.ctypes.data_as(D_PTR)  # noqa: E731
    args = (ptr(c["q"]), ptr(c["D"]), ptr(c["T"]), ptr(pose), ptr(ins),
            br.ctypes.data_as(ctypes.POINTER(ctypes.c_int)), ctypes.c_long(m), ctypes.c_long(reps))
    t = [min(dll.fx_time(w, *args) for _ in range(repeats)) for w in range(4)]
    return {"nominal": nominal, "fk": t[0], "ik": t[1], "nominal_fk": t[2], "nominal_ik": t[3],
            "fk_ratio": t[0] / t[2], "ik_ratio": t[1] / t[3], "cases": m}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="ns per call of the generated kinematics")
    ap.add_argument("--out", default="build/bench.json")
    ap.add_argument("--quick", action="store_true", help="tiny counts: checks the harness runs, measures nothing")
    ap.add_argument("--arms", nargs="*")
    ap.add_argument("--no-derive", action="store_true")
    ap.add_argument("--no-diagnose", action="store_true")
    args = ap.parse_args(argv)
    # Short timed batches, many turns: on a shared host the best of many short runs is the one
    # no other job interrupted.
    m, reps, repeats, points = (64, 2, 2, 256) if args.quick else (256, 200, 41, 200_000)
    out = Path(args.out)
    build = out.parent / "bench"
    build.mkdir(parents=True, exist_ok=True)
    found = [a for a in find_arms() if not args.arms or a.name in args.arms]
    arms = [a for a in found if not a.effects]      # arms with effects: time_effects below
    effect_arms = [a for a in found if a.effects]
    results = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                           "python": platform.python_version(), "numpy": np.__version__,
                           "cflags": " ".join(CFLAGS), "cpus": os.cpu_count()},
               "quick": args.quick, "arms": {}}
    for arm in arms:
        dll, calls = build_library(arm, build)
        c = cases(arm, m)
        r = {"repeats": repeats, "numpy_points": points, "calls_per_repeat": m * reps,
             "calls": {f: f"{calls[f].text()}; {calls[f].edges} data dependencies" for f in calls}}
        ctl = controller_inputs(arm, c)
        r["ik_agreement"] = check_agreement(dll, c)
        r["controller_check"] = check_controller(dll, ctl)
        r["c"] = time_c(dll, calls, c, ctl, reps, repeats)
        r["numpy"] = time_numpy(arm, points, repeats)
        for fn in ("fk", "ik"):
            t = r["c"][fn]
            t["ratio_to_casadi"] = t["generated_c"] / t["casadi_c"]
            t["ratio_to_floor"] = t["generated_c"] / t["floor"]
            t["ratio_to_floor_inline"] = t["generated_c"] / t["floor_inline"]
            t["ratio_to_floor_independent"] = t["generated_c"] / t["floor_independent"]
            if "floor_thesis" in t:
                t["ratio_to_floor_thesis"] = t["generated_c"] / t["floor_thesis"]
        results["arms"][arm.name] = r
        print_table(arm.name, r)
    for arm in effect_arms:
        r = time_effects(arm, build, m, reps, repeats)
        results.setdefault("effects", {})[arm.name] = r
        print(f"\n{arm.name} (effects, inputs {', '.join(arm.inputs)}), C double, ns per call: "
              f"fk {r['fk']:.1f} (nominal {r['nominal']} {r['nominal_fk']:.1f}, {r['fk_ratio']:.1f} x), "
              f"ik {r['ik']:.1f} (nominal {r['nominal_ik']:.1f}, {r['ik_ratio']:.1f} x)")
    results["plant_statics"] = time_plant_statics(*((16, 2) if args.quick else (500, 15)))
    ps = results["plant_statics"]
    print(f"\nplant equilibrium, {ps['poses']} feng3 poses: linear {ps['ms']['linear']:.2f} ms, "
          f"second-order {ps['ms']['second-order']:.2f} ms ({ps['ratio']:.1f} x)")
    if not args.no_derive:
        results["derive_s"] = time_derive([a.name for a in arms])
        print(f"\nflexarm derive (s, one fresh process per arm): {results['derive_s']}")
    if not args.no_diagnose:
        results["diagnose_s"] = time_diagnose(limit=2 if args.quick else 20)
        print(f"flexarm diagnose (s per recording): {results['diagnose_s']}")
        results["open_world_100"] = time_open_world(Path(args.out).parent / "bench_open_world")
        print(f"flexarm diagnose, 100 poses, open search (s, fresh process, best of 3; issue 11 asks <= 3 s): "
              f"{results['open_world_100']}")
    results["startup"] = time_startup(Path(args.out).parent / "bench_startup", repeats=1 if args.quick else 5)
    print("\nfresh process (median s, wall / CPU; x the numpy import):")
    for label, r in results["startup"].items():
        print(f"  {label:<42} {r['seconds']:7.3f} / {r['cpu_seconds']:6.3f}   x{r['ratio_to_numpy_import']}")
    out.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"\nbench: written {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
