"""`flexarm zconstants ARM.yaml [--json] [--symbolic]`: per link Z1..Z6 and the compliances."""
from __future__ import annotations

from flexarm import arms as shipped
from flexarm import jsonout
from flexarm import tolerances as tol
from flexarm.errors import InputError
from flexarm.numbers import option_float


def add_arguments(p):
    p.add_argument("arm", help="arm file (YAML), or a shipped arm's name (flexarm arms)")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    p.add_argument("--symbolic", action="store_true",
                   help="also print the closed forms of a uniform link in the geometry symbols")
    p.add_argument("--timeout", type=option_float, default=tol.SYMBOLIC_TIMEOUT_S, metavar="SECONDS",
                   help="per link: past this, the integrals are done by quadrature "
                        f"(default {tol.SYMBOLIC_TIMEOUT_S:g})")


def run(args) -> int:
    if not 0 < args.timeout <= 3600:
        raise InputError(f"--timeout: must be between 0 and 3600 seconds, got {args.timeout:g}")
    shipped.read(args.arm)                 # a missing file is said before SymPy is imported
    import sympy as sp

    from flexarm.derive import beam
    from flexarm.derive.armfile import load_arm
    arm = load_arm(args.arm)
    beams = beam.arm_beams(arm, timeout=args.timeout)
    out = {"arm": arm.name, "links": [b.as_dict() for b in beams]}
    if args.symbolic:
        u = beam.uniform_symbolic()
        out["uniform_closed_forms"] = {f"Z{i + 1}": str(sp.factor(z)) for i, z in enumerate(u.Z)}
        g = beam.general_symbolic()
        out["general_forms"] = {f"Z{i + 1}": str(sp.simplify(z)) for i, z in enumerate(g.Z)}
    if args.json:
        jsonout.emit(out, args.arm)
        return 0
    print(f"arm {arm.name}: {len(beams)} link(s)")
    for i, (k, b) in enumerate(zip(arm.links, beams), 1):
        print(f"link {i}: L = {k.length:g}, method {b.method}, Z from {b.Z_source}")
        if b.Z is not None:
            print("  Z1..Z6 = " + ", ".join(f"{z:.6g}" for z in b.Z))
        if b.Z_derived is not None and b.Z_source == "file":
            print("  derived = " + ", ".join(f"{z:.6g}" for z in b.Z_derived))
        if b.compliance is not None:
            C = b.compliance
            print(f"  D   = {C[0, 0]:.6g} Ft + {C[0, 1]:.6g} M0 + {C[0, 2]:.6g} c")
            print(f"  dth = {C[1, 0]:.6g} Ft + {C[1, 1]:.6g} M0 + {C[1, 2]:.6g} c")
        for n in b.notes:
            print(f"  note: {n}")
    if args.symbolic:
        print("uniform link (derived from the energy, in L, H_j, U_j, EI, G):")
        for k, v in out["uniform_closed_forms"].items():
            print(f"  {k} = {v}")
        print("any EI(l), G(l) (eqs. 2.15-2.16, integrals from the free end):")
        for k, v in out["general_forms"].items():
            print(f"  {k} = {v}")
    return 0
