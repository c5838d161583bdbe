"""C99 target: <name>.h, <name>.c (double and float variants) and <name>_constants.h."""
from flexarm.derive.backends.c.render import render

__all__ = ["render"]
