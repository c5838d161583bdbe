"""`flexarm arms [--json]`: the arms shipped with flexarm, whose names every command that takes
an arm file accepts (`flexarm simulate feng3 --target 40 20 0`)."""
from __future__ import annotations

from flexarm import arms as shipped
from flexarm import jsonout
from flexarm.data import SPEC_EXAMPLES


def add_arguments(p):
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")


def _summary(path) -> str:
    """The arm file's first comment line: what the arm is (each file opens with its source)."""
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""


def run(args) -> int:
    from flexarm.derive.armfile import load_arm
    rows = []
    for name in shipped.names():
        path = shipped.HERE / f"{name}.yaml"
        arm = load_arm(path)
        rows.append({"name": name, "links": len(arm.links), "lengths": list(arm.lengths),
                     # a plant needs each link's stiffness; identified arms carry Z only
                     "simulate": all(k.EI is not None for k in arm.links),
                     "about": _summary(path), "path": str(path)})
    if args.json:
        jsonout.emit({"arms": rows, "examples": str(SPEC_EXAMPLES)}, "flexarm arms")
        return 0
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        lengths = ", ".join(f"{v:g}" for v in r["lengths"])
        print(f"{r['name']:<{width}}  {r['links']} link(s) ({lengths})"
              f"{'' if r['simulate'] else ', Z only (no plant)'}  {r['about']}")
    print(f"\nfiles: {shipped.HERE}")
    print(f"spec examples (arm files and recordings for `flexarm diagnose`): {SPEC_EXAMPLES}")
    return 0
