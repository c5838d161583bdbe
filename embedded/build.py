"""`python embedded/build.py --out build/embedded` (`make embedded`): the generated C
(and the C controller, when present) on the targets it is written for, and hardened.

For every arm under generated/ that has C (`<name>.c`, `<name>.h`):
1. Cortex-M4F: the float variant, `-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard`,
   with `-Wall -Wextra -Werror -Wdouble-promotion`; code size of each function at -O2 and -Os;
   a bare-metal image linked against newlib must contain no software-double helper.
2. ARM Linux: a test-vector driver (embedded/replay.c) cross-compiled with arm-linux-gnueabihf-gcc,
   run under qemu-arm, its results compared with the same driver built for the host (double to
   tolerances.EMBEDDED_DOUBLE_ABS, float to EMBEDDED_FLOAT_REL).
3. Sanitizers: the host driver built with -fsanitize=address,undefined, run over the vectors and
   over hostile inputs (NaN, Inf, huge, denormal, bad branch).
4. Fuzzing: a bounded libFuzzer run (clang, ASan, UBSan) of embedded/fuzz_arm.c over the
   kinematics and the controller step (tests/test_fuzz_contract.py does the same through
   hypothesis and ctypes where clang is missing).
The C controller (runtime/c/controller.c) is built in float and double; embedded/controller_shim.c
puts one step of each behind the same call. Design: docs/adr/0004.

A missing toolchain is reported and its step skipped; `--require-toolchains` (CI) makes that an
error. Exit status 1 if any step fails. Imports no sympy: the generated numpy module and
flexarm.conventions give the test poses.
"""
from __future__ import annotations

import argparse
import functools
import importlib
import json
import math
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flexarm import conventions
from flexarm import tolerances as tol
from flexarm.names import identifier

REPO = Path(__file__).resolve().parents[1]
GENERATED = REPO / "generated"
FUZZ = REPO / "embedded"
CONTROLLER_C = REPO / "runtime" / "c"

M4F_ARCH = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion")
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer", "-g", "-O1")
# Software double-precision routines of the ARM EABI: in the float image they would mean a silent
# promotion to double, executed in software at ~50x the cost on a single-precision FPU.
SOFT_DOUBLE = re.compile(r"^__aeabi_(d\w+|[ilu]2d|f2d|d2[filu]\w*)$")
# The double-precision libm: called from float code it means the same silent promotion.
DOUBLE_LIBM = frozenset("sin cos tan asin acos atan atan2 sqrt exp log pow fmax fmin fabs hypot "
                        "remainder fmod floor ceil round trunc copysign".split())

INSTALL_HINT = {
    "arm-none-eabi-gcc": "gcc-arm-none-eabi libnewlib-arm-none-eabi",
    "arm-none-eabi-nm": "gcc-arm-none-eabi (binutils-arm-none-eabi)",
    "arm-linux-gnueabihf-gcc": "gcc-arm-linux-gnueabihf libc6-dev-armhf-cross",
    "qemu-arm": "qemu-user",
    "qemu-system-arm": "qemu-system-arm",
    "gcc": "gcc libc6-dev",
    "clang": "clang libclang-rt-dev",
}


class StepFailed(Exception):
    pass


class ToolMissing(Exception):
    pass


@dataclass(frozen=True)
class ArmC:
    """One arm's generated C, found by its files (no list of arm names to keep in step)."""
    name: str
    directory: Path
    n: int
    functions: tuple

    @property
    def source(self) -> Path:
        return self.directory / f"{self.name}.c"

    @property
    def inputs(self) -> tuple:
        """Run-time inputs of an arm derived with effects (its generated kinematics' INPUTS)."""
        if f"{identifier(self.name)}_readings" not in self.functions:
            return ()
        return tuple(self.module().INPUTS)

    @property
    def effects(self) -> bool:
        return f"{identifier(self.name)}_readings" in self.functions

    def module(self):
        return importlib.import_module(f"flexarm.generated.{self.name}.kinematics")

    def input_values(self, rng, count: int) -> np.ndarray:
        """Run-time inputs of the cases: a payload up to twice the arm file's, columns (a
        temperature) in 10..30."""
        cols = [rng.uniform(0.0, 2.0 * max(1.0, self.module().PAYLOAD), count) if k == "payload"
                else rng.uniform(10.0, 30.0, count) for k in self.inputs]
        return np.stack(cols, axis=-1) if cols else np.zeros((count, 0))

    def defines(self) -> list[str]:
        """Preprocessor flags of embedded/arm_glue.h and embedded/controller_shim.c for this arm."""
        ident = identifier(self.name)
        effects = ["-DARM_EFFECTS", f"-DARM_N_INPUTS={len(self.inputs)}"] if self.effects else []
        return [*effects, f'-DARM_HEADER="{self.name}.h"', f"-DARM_N={self.n}", f"-DARM_PREFIX={ident}",
                f"-DARM_UPPER={ident.upper()}",
                f"-DFA_SHIM_MAX_ITERATIONS={tol.MAX_CONTROL_ITERATIONS}",
                f"-I{self.directory}", f"-I{CONTROLLER_C}", f"-I{FUZZ}"]

    def lengths(self) -> tuple:
        return tuple(float(v) for v in self.module().LENGTHS)


def find_arms(root: Path = GENERATED) -> list[ArmC]:
    arms = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        header, source = d / f"{d.name}.h", d / f"{d.name}.c"
        constants = d / f"{d.name}_constants.h"
        if not (header.exists() and source.exists() and constants.exists()):
            continue
        m = re.search(r"#define\s+\w+_N_LINKS\s+(\d+)", constants.read_text())
        if not m:
            raise StepFailed(f"{constants}: no *_N_LINKS define")
        protos = tuple(re.findall(rf"^int\s+({re.escape(identifier(d.name))}_\w+)\s*\(", header.read_text(), re.M))
        arms.append(ArmC(d.name, d, int(m.group(1)), protos))
    return arms


CONTROLLER = CONTROLLER_C / "controller.c"
SECOND_ORDER_C = CONTROLLER_C / "second_order.c"      # the second-order controller (docs/adr/0012)
SHIM = FUZZ / "controller_shim.c"


def units(arm: ArmC, main: Path | None, *, double=True) -> list[tuple[Path, tuple]]:
    """Translation units of one program (or, main=None, library): (source, extra flags).
    controller.h fixes its precision per unit, so the controller and its shim are built once
    per precision."""
    precisions = [(), ("-DFA_FLOAT",)] if double else [("-DFA_FLOAT",)]
    out = [(arm.source, ())]
    for p in precisions:
        out += [(CONTROLLER, p), (SECOND_ORDER_C, p), (SHIM, p)]
    return out + ([(main, () if double else ("-DFA_FLOAT",))] if main else [])


def build(cc: str, arm: ArmC, main: Path | None, exe: Path, cflags, ldflags=(), double=True) -> Path:
    """Compile the units of `main`'s program separately with cflags, link them into exe."""
    objs = []
    for src, extra in units(arm, main, double=double):
        obj = exe.parent / f"{exe.name}.{src.stem}{'_f' if extra else ''}.o"
        run([cc, *cflags, *extra, *arm.defines(), "-c", src, "-o", obj])
        objs.append(obj)
    run([cc, *cflags, *ldflags, *objs, "-o", exe, "-lm"])
    return exe


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise ToolMissing(f"{name} not found (Debian: apt-get install --no-install-recommends "
                          f"{INSTALL_HINT.get(name, name)})")
    return path


def run(cmd, *, stdin: str | None = None, ok=(0,), env=None, timeout=600) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], input=stdin, capture_output=True, text=True,
                          env=env, timeout=timeout)
    if proc.returncode not in ok:
        shown = " ".join(str(c) for c in cmd)
        raise StepFailed(f"`{shown}` exited {proc.returncode}\n{proc.stderr[-4000:]}")
    return proc


# ------------------------------------------------------------------------------ test vectors

def _fmt(values) -> str:
    return " ".join(float(v).hex() for v in values)


def sample_cases(arm: ArmC, count: int, seed: int = 6) -> dict:
    """Interior cases: random joint angles, thesis-sized deflections, and the poses they reach.

    The elbow stays away from straight (|q2| >= 0.3) so that no pose is within rounding of the
    workspace boundary, where two machines could legitimately disagree on reachability.
    """
    rng = np.random.default_rng(seed)
    n, L = arm.n, arm.lengths()
    q = rng.uniform(-math.pi, math.pi, (count, n))
    if n >= 2:
        q[:, 1] = rng.choice([-1.0, 1.0], count) * rng.uniform(0.3, 2.8, count)
    D = rng.uniform(-0.5, 0.5, (count, n))
    T = rng.uniform(-0.02, 0.02, (count, n))
    x, y, phi = conventions.forward(q, D, T, L)
    return {"q": q, "D": D, "T": T, "pose": np.ascontiguousarray(np.stack([x, y, phi], axis=-1))}


STRAIN = 2e-4          # gauge strains of the cases: a few hundred microstrain, as in Table II


def vector_lines(arm: ArmC, count: int = 200, seed: int = 6) -> list[str]:
    """FK at random joint angles, IK of the poses they reach on both branches, and one controller
    step from measured angles near those (strains of gauge size, target the pose), in double and
    float."""
    c = sample_cases(arm, count, seed)
    rng = np.random.default_rng(seed + 1)
    q_meas = c["q"] + rng.uniform(-0.01, 0.01, c["q"].shape)
    strains = rng.uniform(-STRAIN, STRAIN, (count, 2 * arm.n))
    inputs = arm.input_values(np.random.default_rng(seed + 2), count)
    lines = []
    for i, (q, D, T, pose) in enumerate(zip(c["q"], c["D"], c["T"], c["pose"])):
        ins = list(inputs[i])
        for op in ("fk", "fkf"):
            lines.append(f"{op} {_fmt([*q, *D, *T, *ins])}")
        for op in ("ik", "ikf"):
            for branch in (1, -1):
                lines.append(f"{op} {_fmt([*pose, *D, *T, branch, *ins])}")
        branch = 1 if arm.n < 2 or q[1] >= 0 else -1
        for op in ctl_ops(arm):
            lines.append(f"{op} {_fmt([*pose, *q_meas[i], *strains[i], branch, *ins])}")
    return lines


def ctl_ops(arm: ArmC) -> tuple:
    """The controller steps the drivers run for this arm: the linear one, and the second-order
    one (docs/adr/0012) when the arm has its link statics; each in double and float."""
    return ("ctl", "ctlf") + (("ctlso", "ctlsof") if so_step(arm) else ())


def so_step(arm: ArmC) -> bool:
    """The drivers run the second-order step (arm_glue.h ARM_SO_STEP): the arm has the link
    statics and no effects (the second-order controller takes none, docs/adr/0014)."""
    return bool(so_nodes(arm)) and not arm.effects


HOSTILE = (math.nan, -math.nan, math.inf, -math.inf, 1e300, -1e300, 1e38, 3.4e38, 5e-324,
           -1e-310, 1e-40, 0.0, -0.0, 1.7976931348623157e308)


def hostile_lines(arm: ArmC) -> list[str]:
    """A valid case with one input at a time replaced by a hostile value; bad branches; far poses."""
    n, L = arm.n, arm.lengths()
    q = np.linspace(0.3, 1.1, n)
    D, T = np.full(n, 0.1), np.full(n, 0.004)
    x, y, phi = conventions.forward(q, D, T, L)
    ins = list(arm.input_values(np.random.default_rng(3), 1)[0])      # inputs follow the branch
    fk_in, ik_in = [*q, *D, *T], [x, y, phi, *D, *T]
    ctl_in = [x, y, phi, *q, *np.full(2 * n, STRAIN / 2)]
    lines = []
    for values, ops in ((fk_in, ("fk", "fkf")), (ik_in, ("ik", "ikf")), (ctl_in, ctl_ops(arm))):
        tail = [] if ops[0] == "fk" else [1]
        whole = values + tail + ins
        for k in range(len(whole)):
            if tail and k == len(values):
                continue                                  # the branch: below
            for bad in HOSTILE:
                v = list(whole)
                v[k] = bad
                for op in ops:
                    lines.append(f"{op} {_fmt(v)}")
        for branch in ([] if ops[0] == "fk" else (0, 2, -3, 1e9, math.nan)):
            for op in ops:
                lines.append(f"{op} {_fmt(values + [branch] + ins)}")
    reach = sum(L)
    for scale in (1.01, 2.0, 1e6):
        for op in ("ik", "ikf"):
            lines.append(f"{op} {_fmt([reach * scale, 0.0, 0.0, *D, *T, 1, *ins])}")
        for op in ctl_ops(arm):
            lines.append(f"{op} {_fmt([reach * scale, 0.0, 0.0, *q, *np.zeros(2 * n), 1, *ins])}")
    return lines


def parse_results(text: str) -> list[tuple]:
    out = []
    for line in text.splitlines():
        op, status, *vals = line.split()
        out.append((op, int(status), [float.fromhex(v) if "nan" not in v else math.nan for v in vals]))
    return out


def compare(reference: list, other: list, scaled: bool, redundant=None, cases=None) -> list[str]:
    """Differences of `other` from `reference`: statuses must agree, values to the tolerances.

    scaled=False (interior cases): double to EMBEDDED_DOUBLE_ABS absolute; scaled=True (hostile
    inputs, outputs may be huge): the same bound relative to max(1, |value|). Float always relative.
    `redundant` (an ArmC of 4-6 links) with `cases` (the input lines): the IK of a redundant arm has
    many exact answers, and the last bit of a libm can pick another one near a choice (ADR 0009),
    so its joint angles are checked by the pose they reach (the generated numpy fk, to
    EMBEDDED_DOUBLE_ABS or EMBEDDED_FLOAT_REL), and the controller's commands, IKs of a corrected
    target, by their statuses.
    """
    if len(reference) != len(other):
        return [f"{len(other)} results, expected {len(reference)}"]
    bad = []
    fk = None
    if redundant is not None:
        fk = importlib.import_module(f"flexarm.generated.{redundant.name}.kinematics").fk
    for i, ((op, st, ref), (op2, st2, val)) in enumerate(zip(reference, other)):
        if op != op2 or st != st2:
            bad.append(f"case {i + 1}: {op2} status {st2}, host {op} status {st}")
            continue
        if not _succeeded(op, st):
            continue
        if fk is not None and (op.startswith("ctl") or (scaled and op in ("ik", "ikf"))):
            continue          # hostile inputs of a redundant arm: the statuses are the contract
        if fk is not None and op in ("ik", "ikf"):
            n = redundant.n
            args = [float(v) if "0x" not in v else float.fromhex(v) for v in cases[i].split()[1:]]
            pose, D, T = args[:3], args[3:3 + n], args[3 + n:3 + 2 * n]
            inputs = dict(zip(redundant.inputs, args[3 + 2 * n + 1:]))     # after the branch
            reach = np.array(fk(np.array(val), np.array(D), np.array(T), **inputs), dtype=float)
            d = np.abs(reach - np.array(pose))
            d[2] = abs((reach[2] - pose[2] + math.pi) % (2 * math.pi) - math.pi)
            limit = (tol.EMBEDDED_FLOAT_REL if op.endswith("f") else tol.EMBEDDED_DOUBLE_ABS) * max(1.0, *map(abs, pose))
            if not np.all(d <= limit):
                bad.append(f"case {i + 1} {op}: its answer reaches {reach.tolist()}, not the target {pose} "
                           f"(|diff| {float(np.max(d)):.3g} > {limit:.3g})")
            continue
        for j, (a, b) in enumerate(zip(ref, val)):
            scale = max(1.0, abs(a)) if (scaled or op.endswith("f")) else 1.0
            limit = (tol.EMBEDDED_FLOAT_REL if op.endswith("f") else tol.EMBEDDED_DOUBLE_ABS) * scale
            if not abs(a - b) <= limit:
                bad.append(f"case {i + 1} {op} output {j}: {b!r} vs host {a!r} (|diff| {abs(a - b):.3g} > {limit:.3g})")
    return bad


# ------------------------------------------------------------------------------------ steps

def m4f_step(arm: ArmC, out: Path) -> dict:
    cc, nm = tool("arm-none-eabi-gcc"), tool("arm-none-eabi-nm")
    size = tool("arm-none-eabi-size")
    sizes = {}
    for opt in ("-O2", "-Os"):
        for src, extra in ((arm.source, ()), (CONTROLLER, ("-DFA_FLOAT",)), (SECOND_ORDER_C, ("-DFA_FLOAT",))):
            obj = out / f"{arm.name}_m4f{opt}.{src.stem}.o"
            run([cc, *M4F_ARCH, opt, *STRICT, *extra, "-ffunction-sections", "-fdata-sections",
                 *arm.defines(), "-c", src, "-o", obj])
            for line in run([nm, "--print-size", "--size-sort", "--radix=d", obj]).stdout.splitlines():
                parts = line.split()
                if len(parts) == 4 and parts[2] in "Tt":
                    sizes.setdefault(parts[3], {})[opt] = int(parts[1])
    promoted = {}
    for obj in out.glob(f"{arm.name}_m4f-O2.*.o"):
        for section, sym in _relocations(obj):
            float_code = obj.stem.endswith((CONTROLLER.stem, SECOND_ORDER_C.stem)) or section.endswith("_f")
            if float_code and (SOFT_DOUBLE.match(sym) or sym in DOUBLE_LIBM):
                promoted.setdefault(section, set()).add(sym)
    if promoted:
        raise StepFailed(f"{arm.name}: float code calls double precision: " + "; ".join(
            f"{sec}: {', '.join(sorted(syms))}" for sec, syms in sorted(promoted.items())))
    elf = out / f"{arm.name}_m4f.elf"
    objs = []
    for src, extra in ((arm.source, ()), (CONTROLLER, ("-DFA_FLOAT",)), (FUZZ / "m4f_main.c", ("-DFA_FLOAT",))):
        obj = out / f"{arm.name}_m4f_image.{src.stem}.o"
        run([cc, *M4F_ARCH, "-O2", *STRICT, *extra, "-ffunction-sections", "-fdata-sections",
             *arm.defines(), "-c", src, "-o", obj])
        objs.append(obj)
    run([cc, *M4F_ARCH, "-O2", *objs, "--specs=nano.specs", "--specs=nosys.specs",
         "-Wl,--gc-sections", "-o", elf, "-lm"])
    symbols = [ln.split()[-1] for ln in run([nm, elf]).stdout.splitlines() if ln.strip()]
    text, data, bss = (int(v) for v in run([size, elf]).stdout.splitlines()[1].split()[:3])
    return {"function_bytes": sizes, "image": {"text": text, "data": data, "bss": bss},
            "image_soft_double": sorted(s for s in symbols if SOFT_DOUBLE.match(s))}


def _relocations(obj: Path):
    """(section, symbol) of every relocation in an object built with -ffunction-sections."""
    section = None
    for line in run([tool("arm-none-eabi-objdump"), "-r", obj]).stdout.splitlines():
        m = re.match(r"RELOCATION RECORDS FOR \[(.+)\]:", line)
        if m:
            section = m.group(1)
            continue
        parts = line.split()
        if section and len(parts) == 3 and re.match(r"^[0-9a-f]+$", parts[0]):
            yield section, parts[2].split("+")[0].split("-")[0]


@functools.lru_cache(maxsize=None)
def host_replay(arm: ArmC, out: Path) -> Path:
    """The test-vector driver for the host, built once per run: the reference of every target."""
    return build(tool("gcc"), arm, FUZZ / "replay.c", out / f"{arm.name}_replay_host", ("-O2", *STRICT))


def armlinux_step(arm: ArmC, out: Path, lines: list[str], hostile: list[str]) -> dict:
    cross, qemu = tool("arm-linux-gnueabihf-gcc"), tool("qemu-arm")
    main = FUZZ / "replay.c"
    host = host_replay(arm, out)
    # Static: qemu-arm then needs no ARM sysroot (-L) at run time.
    target = build(cross, arm, main, out / f"{arm.name}_replay_armhf", ("-O2", *STRICT), ("-static",))
    return compare_runs(arm, "ARM Linux", [host], [qemu, target], lines, hostile)


def so_nodes(arm: ArmC) -> int:
    """Nodes per link of the arm's second-order link statics (0: it has none)."""
    m = re.search(r"#define\s+\w+_SO_NODES\s+(\d+)", (arm.directory / f"{arm.name}_constants.h").read_text())
    return int(m.group(1)) if m else 0


def m4f_cost_step(arm: ArmC, out: Path) -> dict:
    """Instructions of one float controller step, linear and second-order, on QEMU's Cortex-M4F
    (embedded/m4f_cost.c): each program run with one step and with none, every instruction
    logged (-singlestep -d exec,nochain), the difference counted; and the second-order image's
    extra code and constants. QEMU counts instructions, not cycles: on the M4 most take one
    cycle, a load two, a float division 14, so cycles are about 1.2-1.5 times the count."""
    cc, qemu, size = tool("arm-none-eabi-gcc"), tool("qemu-system-arm"), tool("arm-none-eabi-size")
    if not so_nodes(arm):
        return {"skipped": "no second-order link statics"}
    c = sample_cases(arm, 1, seed=6)
    rng = np.random.default_rng(7)
    case = [*c["pose"][0], *(c["q"][0] + rng.uniform(-0.01, 0.01, arm.n)),
            *rng.uniform(-STRAIN, STRAIN, 2 * arm.n), *arm.input_values(rng, 1)[0]]
    # an arm with effects: its linear step (with its inputs); the second-order controller does
    # not take effects (docs/adr/0014)
    kinds = ((1, "linear"),) if arm.effects else ((1, "linear"), (2, "second_order"))
    cflags = (*M4F_ARCH, "-O2", *STRICT, "-ffunction-sections", "-fdata-sections", "-DFA_FLOAT")
    start = out / f"{arm.name}_cost_startup.o"
    run([cc, *cflags, "-c", FUZZ / "m4f_startup.c", "-o", start])
    counts, texts = {}, {}
    for kind, label in kinds:
        for steps in (0, 1):
            exe = out / f"{arm.name}_cost_{label}_{steps}.elf"
            objs = []
            for src in (arm.source, CONTROLLER, SECOND_ORDER_C, FUZZ / "m4f_cost.c"):
                obj = out / f"{exe.stem}.{src.stem}.o"
                extra = [f"-DCOST_KIND={kind}", f"-DCOST_STEPS={steps}",
                         "-DCOST_IN=" + ", ".join(f"{float(np.float32(v))!r}f" for v in case)]
                run([cc, *cflags, *extra, *arm.defines(), "-c", src, "-o", obj])
                objs.append(obj)
            run([cc, *cflags, start, *objs, "-T", FUZZ / "mps2_an386.ld", "-nostartfiles",
                 "--specs=rdimon.specs", "-Wl,--gc-sections", "-o", exe, "-lm"])
            log = out / f"{exe.stem}.log"
            run([qemu, *M4F_BOARD, "-singlestep", "-d", "exec,nochain", "-D", log, "-kernel", exe], timeout=600)
            with open(log, errors="replace") as fh:
                counts[(label, steps)] = sum(1 for line in fh if line.startswith("Trace"))
            log.unlink()
            texts[(label, steps)] = int(run([size, exe]).stdout.splitlines()[1].split()[0])
    lin = counts[("linear", 1)] - counts[("linear", 0)]
    if arm.effects:
        return {"instructions": {"linear": lin}, "text_bytes": {"linear": texts[("linear", 1)]},
                "case": [float(v) for v in case]}
    so = counts[("second_order", 1)] - counts[("second_order", 0)]
    return {"instructions": {"linear": lin, "second_order": so, "ratio": so / lin},
            "text_bytes": {"linear": texts[("linear", 1)], "second_order": texts[("second_order", 1)]},
            "so_nodes": so_nodes(arm), "case": [float(v) for v in case]}


M4F_BOARD = ("-M", "mps2-an386", "-cpu", "cortex-m4", "-display", "none", "-serial", "none",
             "-monitor", "none", "-semihosting-config", "enable=on,target=native")


def m4f_qemu_step(arm: ArmC, out: Path, lines: list[str], hostile: list[str]) -> dict:
    """The test-vector driver built bare-metal for the Cortex-M4F (newlib, semihosting I/O) and
    run on QEMU's MPS2 AN386 board, against the host build: the float code on the single
    precision FPU it is written for, with newlib's libm instead of glibc's (double there is
    software emulation)."""
    cc, qemu = tool("arm-none-eabi-gcc"), tool("qemu-system-arm")
    main = FUZZ / "replay.c"
    host = host_replay(arm, out)
    cflags = (*M4F_ARCH, "-O2", *STRICT, "-ffunction-sections", "-fdata-sections")
    start = out / f"{arm.name}_m4f_startup.o"
    run([cc, *cflags, "-c", FUZZ / "m4f_startup.c", "-o", start])
    target = build(cc, arm, main, out / f"{arm.name}_replay_m4f.elf", cflags,
                   (start, "-T", FUZZ / "mps2_an386.ld", "-nostartfiles", "--specs=rdimon.specs",
                    "-Wl,--gc-sections"))
    return compare_runs(arm, "Cortex-M4F (qemu-system-arm)", [host], [qemu, *M4F_BOARD, "-kernel", target],
                        lines, hostile)


def compare_runs(arm: ArmC, what: str, host_cmd, target_cmd, lines: list[str], hostile: list[str]) -> dict:
    """Run the interior and the hostile cases through the host and the target driver; any
    difference beyond the tolerances (compare) fails the step."""
    report = {}
    for label, cases, scaled in (("vectors", lines, False), ("hostile", hostile, True)):
        text = "\n".join(cases) + "\n"
        ref = parse_results(run(host_cmd, stdin=text).stdout)
        got = parse_results(run(target_cmd, stdin=text).stdout)
        bad = compare(ref, got, scaled, arm if arm.n >= 4 else None, cases)
        if bad:
            raise StepFailed(f"{arm.name} {label}: {what} differs from host in {len(bad)} "
                             "place(s):\n  " + "\n  ".join(bad[:10]))
        worst = _worst(ref, got)
        report[label] = {"cases": len(cases), "max_abs_diff_double": worst[0],
                         "max_rel_diff_float": worst[1], "statuses": _status_counts(ref)}
    return report


def _succeeded(op: str, status: int) -> bool:
    """Kinematics succeed with OK (0); the controller with CONVERGED (0) or MOVE (1)."""
    return status <= 1 if op.startswith("ctl") else status == 0


def _status_counts(results) -> dict:
    counts = {}
    for op, st, _ in results:
        counts[f"{op}:{st}"] = counts.get(f"{op}:{st}", 0) + 1
    return dict(sorted(counts.items()))


def _worst(ref, got):
    d = f = 0.0
    for (op, st, a), (_, _, b) in zip(ref, got):
        if not _succeeded(op, st):
            continue
        for x, y in zip(a, b):
            if op.endswith("f"):
                f = max(f, abs(x - y) / max(1.0, abs(x)))
            else:
                d = max(d, abs(x - y))
    return d, f


SANITIZER_ENV = {"ASAN_OPTIONS": "halt_on_error=1:detect_leaks=1:abort_on_error=0",
                 "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}


def sanitizer_step(arm: ArmC, out: Path, lines: list[str], hostile: list[str]) -> dict:
    exe = build(tool("gcc"), arm, FUZZ / "replay.c", out / f"{arm.name}_replay_asan",
                (*SANITIZE, *STRICT), SANITIZE)
    text = "\n".join(lines + hostile) + "\n"
    proc = run([exe], stdin=text, env={"PATH": "/usr/bin:/bin", **SANITIZER_ENV}, ok=(0, 1))
    if proc.returncode or "runtime error" in proc.stderr or "Sanitizer" in proc.stderr:
        raise StepFailed(f"{arm.name}: sanitizer run failed (exit {proc.returncode}): "
                         f"{proc.stderr[-3000:] or 'a success status with a non-finite output'}")
    return {"cases": len(lines) + len(hostile), "flags": " ".join(SANITIZE)}


FUZZ_FLAGS = ("-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=all", "-g", "-O1")


def fuzz_step(arm: ArmC, out: Path, runs: int, seconds: int, lines: list[str]) -> dict:
    cc = tool("clang")
    exe = out / f"{arm.name}_fuzz"
    try:
        build(cc, arm, FUZZ / "fuzz_arm.c", exe, (*FUZZ_FLAGS, *STRICT), FUZZ_FLAGS)
    except StepFailed as e:
        if "libclang_rt.fuzzer" in str(e) or "libclang_rt.asan" in str(e):
            raise ToolMissing("clang has no libFuzzer runtime (Debian: apt-get install "
                              "--no-install-recommends libclang-rt-dev)") from None
        raise
    corpus = out / f"{arm.name}_corpus"
    corpus.mkdir(exist_ok=True)
    for i, line in enumerate(lines[:60] + hostile_lines(arm)[::7]):
        (corpus / f"seed{i:04d}").write_bytes(seed_bytes(line))
    t0 = time.perf_counter()
    proc = subprocess.run([str(exe), f"-runs={runs}", f"-max_total_time={seconds}", "-seed=6",
                           "-print_final_stats=1", f"-artifact_prefix={out}/", str(corpus)],
                          capture_output=True, text=True, timeout=seconds * 4 + 120,
                          env={"PATH": "/usr/bin:/bin", **SANITIZER_ENV})
    if proc.returncode:
        found = re.findall(r"^fuzz_arm: .*\n.*$|^.*runtime error.*$", proc.stderr, re.M)
        crash = re.findall(r"Test unit written to (\S+)", proc.stderr)
        raise StepFailed(f"{arm.name}: fuzzer found a failure (replay: {exe} {' '.join(crash)}):\n"
                         + ("\n".join(found) if found else proc.stderr[-4000:]))
    stats = dict(re.findall(r"stat::(\w+):\s+(\d+)", proc.stderr))
    return {"executions": int(stats.get("number_of_executed_units", 0)),
            "seconds": round(time.perf_counter() - t0, 2), "corpus": len(list(corpus.iterdir()))}


def seed_bytes(line: str) -> bytes:
    """A replay line as a fuzz input (embedded/fuzz_arm.c's format: op byte, then for each
    value a 0xff marker and 8 little-endian bytes of the double)."""
    import struct
    op, *vals = line.split()
    code = {"fk": 0, "ik": 1, "fkf": 2, "ikf": 3, "ctl": 4, "ctlf": 5, "ctlso": 6, "ctlsof": 7}[op]
    return bytes([code]) + b"".join(b"\xff" + struct.pack("<d", float.fromhex(v) if "nan" not in v
                                                          else math.nan) for v in vals)


# ------------------------------------------------------------------------------------- main

@dataclass
class Outcome:
    results: dict = field(default_factory=dict)
    skipped: list = field(default_factory=list)
    failed: list = field(default_factory=list)


def _attempt(outcome: Outcome, arm: ArmC, step: str, fn, *args):
    t0 = time.perf_counter()
    try:
        res = fn(*args)
    except ToolMissing as e:
        outcome.skipped.append(f"{step}: {e}")
        print(f"embedded: SKIPPED {step} for {arm.name}: {e}", flush=True)
        return None
    except (StepFailed, subprocess.TimeoutExpired) as e:
        outcome.failed.append(f"{arm.name} {step}: {e}")
        print(f"embedded: FAILED {step} for {arm.name}: {e}", flush=True)
        return None
    outcome.results.setdefault(arm.name, {})[step] = res
    print(f"embedded: {arm.name} {step} ok ({time.perf_counter() - t0:.1f} s)", flush=True)
    return res


def print_sizes(name: str, m4f: dict):
    print(f"\n{name}: Cortex-M4F code size (bytes; -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard)")
    print(f"  {'function':32s} {'-O2':>7s} {'-Os':>7s}")
    for fn, s in sorted(m4f["function_bytes"].items()):
        print(f"  {fn:32s} {s.get('-O2', '-'):>7} {s.get('-Os', '-'):>7}   "
              + ("" if '-O2' in s else "(inlined at -O2)"))
    im = m4f["image"]
    print(f"  float kinematics and float controller: no double-precision call (checked per function)")
    print(f"  bare-metal image, float FK + IK + controller step (newlib nano, -O2, gc-sections): "
          f"text {im['text']}, data {im['data']}, bss {im['bss']}")
    if m4f["image_soft_double"]:
        print(f"  the image's init converts the generated constants (double only) to float with: "
              f"{', '.join(m4f['image_soft_double'])}")
    print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python embedded/build.py", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="build/embedded", help="build directory")
    ap.add_argument("--require-toolchains", action="store_true",
                    help="a missing cross compiler, qemu or clang is an error (CI)")
    ap.add_argument("--fuzz-runs", type=int, default=1_000_000, help="libFuzzer executions per arm")
    ap.add_argument("--fuzz-seconds", type=int, default=20, help="libFuzzer time bound per arm")
    ap.add_argument("--vectors", type=int, default=200, help="random cases per arm")
    ap.add_argument("--arms", nargs="*", help="arm names (default: every arm with generated C)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    arms = [a for a in find_arms() if not args.arms or a.name in args.arms]
    if not arms:
        print("embedded: no generated C found under generated/ (run `make derive-all`)", file=sys.stderr)
        return 1
    outcome = Outcome()
    for arm in arms:
        lines, hostile = vector_lines(arm, args.vectors), hostile_lines(arm)
        m4f = _attempt(outcome, arm, "cortex-m4f", m4f_step, arm, out)
        if m4f:
            print_sizes(arm.name, m4f)
        cost = _attempt(outcome, arm, "cortex-m4f-cost", m4f_cost_step, arm, out)
        if cost and "instructions" in cost and "second_order" not in cost["instructions"]:
            print(f"  {arm.name}: one float controller step with its effects on the Cortex-M4F (qemu, "
                  f"instructions executed): {cost['instructions']['linear']}; image text "
                  f"{cost['text_bytes']['linear']} B")
        elif cost and "instructions" in cost:
            ins, txt = cost["instructions"], cost["text_bytes"]
            print(f"  {arm.name}: one float controller step on the Cortex-M4F (qemu, instructions executed): "
                  f"linear {ins['linear']}, second-order {ins['second_order']} ({ins['ratio']:.1f} x; "
                  f"{cost['so_nodes']} nodes per link); image text linear {txt['linear']} B, second-order "
                  f"{txt['second_order']} B (its code and constants)")
        for step, fn, what in (("arm-linux-qemu", armlinux_step, "qemu-arm"),
                               ("cortex-m4f-qemu", m4f_qemu_step,
                                "bare-metal Cortex-M4F (qemu-system-arm mps2-an386, newlib)")):
            cmp_ = _attempt(outcome, arm, step, fn, arm, out, lines, hostile)
            if cmp_:
                v = cmp_["vectors"]
                print(f"  {arm.name}: {what} vs host over {v['cases']} cases: max |diff| double "
                      f"{v['max_abs_diff_double']:.3g} (limit {tol.EMBEDDED_DOUBLE_ABS:g}), max rel "
                      f"diff float {v['max_rel_diff_float']:.3g} (limit {tol.EMBEDDED_FLOAT_REL:g})")
        _attempt(outcome, arm, "sanitizers", sanitizer_step, arm, out, lines, hostile)
        _attempt(outcome, arm, "fuzz", fuzz_step, arm, out, args.fuzz_runs, args.fuzz_seconds, lines)
    summary = {"arms": outcome.results, "skipped": outcome.skipped, "failed": outcome.failed}
    (out / "embedded.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    print(f"\nembedded: {len(arms)} arm(s), {len(outcome.failed)} failed, {len(outcome.skipped)} "
          f"skipped; details in {out / 'embedded.json'}")
    if outcome.failed:
        return 1
    if outcome.skipped and args.require_toolchains:
        print("embedded: toolchains missing and --require-toolchains given", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
