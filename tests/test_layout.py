"""The namespace layout of ADR 0001: every package folder is installed under flexarm.*."""
import pathlib
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]
MAPPED = {"flexarm": "flexarm", "arms": "flexarm.arms", "derive": "flexarm.derive",
          "generated": "flexarm.generated", "runtime": "flexarm.runtime", "sim": "flexarm.sim",
          "diagnose": "flexarm.diagnose"}


def _folders(top):
    root = ROOT / top
    yield root
    for d in sorted(root.rglob("*")):
        if d.is_dir() and "__pycache__" not in d.parts and any(f.is_file() for f in d.iterdir()):
            yield d


def test_every_folder_is_listed():
    """A folder not listed is not in the wheel: its code or data (templates, tables, C) would be
    missing from an installed flexarm."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    for top, ns in MAPPED.items():
        assert cfg["package-dir"][ns] == top
        for d in _folders(top):
            rel = d.relative_to(ROOT / top).parts
            name = ".".join((ns, *rel))
            assert name in listed, f"{d} is not in pyproject.toml's packages (as {name})"

def test_no_top_level_derive_or_runtime_importable_from_elsewhere(tmp_path):
    import subprocess
    import sys
    code = ("import importlib.util, flexarm.derive, flexarm.runtime;"
            "print(importlib.util.find_spec('derive') is None and importlib.util.find_spec('runtime') is None)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


def test_spec_links_resolve_in_the_clone():
    """`../../spec/<page>.md` in generated headers and modules and in runtime/c: pages of spec/."""
    import re
    root = pathlib.Path(__file__).resolve().parents[1]
    files = [*root.glob("generated/*/*.h"), *root.glob("generated/*/kinematics.py"), *root.glob("runtime/c/*.h")]
    links = [(f, m) for f in files for m in re.findall(r"\.\./\.\./spec/[a-z-]+\.md", f.read_text())]
    assert len(links) >= len(list(root.glob("generated/*/kinematics.py")))
    for f, link in links:
        assert (f.parent / link).resolve().is_file(), (f, link)
