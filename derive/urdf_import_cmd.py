"""`flexarm import-urdf ROBOT.urdf [--units in|m] [--out ARM.yaml] [--EI VALUE] [--gauges H1 H2 U]`:
write an arm file for a planar serial chain in URDF (flexarm.derive.urdf_import does the work)."""
from __future__ import annotations

import math
import re
import sys
from pathlib import Path

from flexarm import outpaths
from flexarm.errors import InputError
from flexarm.numbers import option_float, parse_decimal


def add_arguments(ap):
    ap.add_argument("urdf", help="URDF file of a planar serial arm")
    ap.add_argument("--units", choices=("in", "m"), default="in",          # urdf_import.UNITS
                    help="units of the arm file: in (inch, lbf) or m (metre, N); default in")
    ap.add_argument("--out", metavar="ARM.yaml", help="write the arm file here (default: stdout)")
    ap.add_argument("--EI", metavar="VALUE", help="bending stiffness of every link, in the arm "
                    "file's units (lbf*in^2 or N*m^2); without it each EI is a placeholder to fill")
    ap.add_argument("--gauges", nargs=3, type=option_float, metavar=("H1", "H2", "U"),
                    help="two strain gauges on every link (URDF has none), at H1*L and H2*L from "
                         "its free end, U from the neutral surface (length unit of the file)")
    ap.add_argument("--name", help="arm name (default: the robot's name, made [a-z0-9_-])")
    ap.add_argument("--tool", metavar="LINK", help="the link the arm ends at, its frame the tool point "
                    "(default: the frame of the fixed joint after the last moving one)")
    ap.add_argument("--tool-offset", nargs=3, type=option_float, metavar=("X", "Y", "Z"),
                    help="the tool point in the tool's frame (or the last link's, where the chain ends "
                         "in a moving joint), in metres as the URDF")


def run(args) -> int:
    EI = None
    if args.EI is not None:
        try:
            EI = parse_decimal(args.EI)
        except ValueError:
            raise InputError(f"--EI: expected a number, got {args.EI!r}") from None
        if not (math.isfinite(EI) and EI > 0):
            raise InputError(f"--EI: must be a positive number, got {args.EI}")
    if args.name is not None and not re.fullmatch(r"[a-z0-9_-]+", args.name):
        raise InputError(f"--name: must match [a-z0-9_-]+, got {args.name!r}")
    if args.gauges is not None:
        h1, h2, u = args.gauges
        if not (0 <= h1 <= 1 and 0 <= h2 <= 1 and h1 != h2 and math.isfinite(u) and u != 0):
            raise InputError(f"--gauges: H1, H2 must be two different fractions in [0, 1] and U a "
                             f"nonzero offset, got {h1:g} {h2:g} {u:g}")
    if args.out:
        outpaths.check_file("--out", args.out, inputs=(args.urdf,))
    try:                # a missing file is said before numpy is imported; read once (a pipe)
        with open(args.urdf, "rb") as f:
            raw = f.read()
    except OSError as exc:
        from flexarm.errors import located
        raise InputError(located(args.urdf, None, "", f"cannot read: {exc.strerror}")) from None
    from flexarm.derive.urdf_import import import_urdf
    if args.tool_offset is not None and not all(math.isfinite(v) for v in args.tool_offset):
        raise InputError(f"--tool-offset: expected three finite numbers, got {args.tool_offset}")
    text, links, notes = import_urdf(args.urdf, args.units, EI, args.name, args.gauges,
                                     args.tool, args.tool_offset, raw=raw)
    if EI is not None:                          # what was written reads back as an arm file
        from flexarm.derive.armfile import loads_arm
        loads_arm(text, args.out or "<import-urdf output>")
    for n in notes + [f"link {i}: {n}" for i, k in enumerate(links, 1) for n in k.notes]:
        print(f"flexarm import-urdf: note: {n}", file=sys.stderr)
    if args.out:
        outpaths.write_file("--out", args.out, lambda p: Path(p).write_text(text))
        print(f"{args.out}: {len(links)} links from {Path(args.urdf).name}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
