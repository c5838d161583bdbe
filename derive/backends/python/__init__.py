"""Plain-numpy target: generated/<name>/kinematics.py, params.py and the package's __init__.py."""
from flexarm.derive.backends.python.render import render

__all__ = ["render"]
