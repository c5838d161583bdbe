"""The namespace layout of ADR 0001: every package folder is installed under flexarm.*."""
import pathlib
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]
MAPPED = {"flexarm": "flexarm", "derive": "flexarm.derive", "generated": "flexarm.generated",
          "runtime": "flexarm.runtime", "sim": "flexarm.sim",
          "diagnose": "flexarm.diagnose"}


def test_every_package_folder_is_listed():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    for top, ns in MAPPED.items():
        assert cfg["package-dir"][ns] == top
        for init in (ROOT / top).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / top).parts
            name = ".".join((ns, *rel))
            assert name in listed, f"{init.parent} has an __init__.py but {name} is not in pyproject.toml's packages"


def test_no_top_level_derive_or_runtime_importable_from_elsewhere(tmp_path):
    import subprocess
    import sys
    code = ("import importlib.util, flexarm.derive, flexarm.runtime;"
            "print(importlib.util.find_spec('derive') is None and importlib.util.find_spec('runtime') is None)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"
