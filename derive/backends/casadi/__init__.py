"""CasADi target: serialized casadi.Functions fk and ik (*.casadi), their loader, and CasADi's
own generated C of them (kept for comparison with ours)."""
from flexarm.derive.backends.casadi.render import render

__all__ = ["render"]
