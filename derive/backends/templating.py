"""The jinja2 environment every template-based backend shares (strict, deterministic)."""
from __future__ import annotations

from pathlib import Path

import jinja2


def environment(backend_dir: Path) -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(Path(backend_dir) / "templates")),
        undefined=jinja2.StrictUndefined,     # a typo in a template fails the derivation
        keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True,
        autoescape=False)


def comment_lines(text: str, prefix: str) -> str:
    return "\n".join((prefix + " " + line).rstrip() for line in text.splitlines())
