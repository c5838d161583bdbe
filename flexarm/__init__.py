"""flexarm: deflection compensation for flexible planar arms.

Sub-packages (each a top-level folder of the repository, see README "Layout"):
  flexarm.derive     the offline compiler (imports sympy): arm files, beam model, kinematics, codegen
  flexarm.generated  code written by `make derive` (plain numpy / CasADi files / C)
  flexarm.runtime    the lean controller (numpy only; its C twin lives in runtime/c)
  flexarm.sim        quasi-static plant, recordings, diagnosis, concealed-effect proof
"""
__version__ = "0.1.0"
