"""The namespace layout of ADR 0001: every package folder is installed under flexarm.*; and the
tests' own layout (README, Tests)."""
import ast
import pathlib
import tomllib

from tests.support import MAPPED

ROOT = pathlib.Path(__file__).resolve().parents[1]
DIAG = ROOT / "diagnose"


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


# --------------------------------------------------------------------------- the tests' own layout

TESTS = ROOT / "tests"


def _test_files():
    return sorted(p for p in TESTS.rglob("test_*.py") if "__pycache__" not in p.parts)


def test_no_test_imports_another_test_or_a_private_name():
    """Shared references and helpers live in tests/support.py; a test file is never a library of
    another, and no test reaches into a private name of the diagnosis or of the support module."""
    bad = []
    for p in _test_files():
        tree = ast.parse(p.read_text())
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                mod = node.module
                if mod.startswith(("tests.test_", "test_")) or (mod.startswith("tests.") and mod.split(".")[-1].startswith("_")):
                    bad.append(f"{p.relative_to(ROOT)}:{node.lineno} imports {mod}")
                if mod.startswith(("flexarm.diagnose", "tests")):
                    for a in node.names:
                        if a.name.startswith("_"):
                            bad.append(f"{p.relative_to(ROOT)}:{node.lineno} imports {mod}.{a.name}")
                        elif mod.startswith("flexarm.diagnose"):
                            aliases[a.asname or a.name] = f"{mod}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith(("tests.test_", "test_")):
                        bad.append(f"{p.relative_to(ROOT)}:{node.lineno} imports {a.name}")
            elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
                  and node.value.startswith("flexarm.diagnose.") and "._" in node.value):
                bad.append(f"{p.relative_to(ROOT)}:{node.lineno} names {node.value}")
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                bad.append(f"{p.relative_to(ROOT)}:{node.lineno} uses {node.value.id}.{node.attr}")
    assert not bad, bad


def test_the_diagnosis_tests_mirror_its_modules():
    """tests/diagnose/test_<module>[_<topic>].py tests diagnose/<module>.py, and
    tests/diagnose/proofs/ the proofs (README, Tests): each file's name starts with a module's."""
    for sub, pkg in (("diagnose", DIAG), ("diagnose/proofs", DIAG / "proofs")):
        modules = {m.stem for m in pkg.glob("*.py") if m.name != "__init__.py"} | {"diagnose_layout"}
        files = sorted((TESTS / sub).glob("test_*.py"))
        assert files, sub
        for f in files:
            name = f.stem[len("test_"):]
            assert any(name == m or name.startswith(m + "_") for m in modules), f"{f.relative_to(ROOT)}: no module {name}"
    # the diagnosis' tests are in tests/diagnose/, none left at the top
    assert not [p.name for p in TESTS.glob("test_*.py") if p.stem[5:].split("_")[0] in ("diagnose", "prove")]
