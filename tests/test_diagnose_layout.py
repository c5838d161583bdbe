"""The diagnosis package's own rules, read from its sources (never by importing them): modules
talk through public names, functions stay short, and the proofs stay apart from the search.

The proofs (the generators, `prove`, `prove --open-world` and their command) check the search
from outside: the generators may not use it (non-circular), and nothing of the diagnosis may use
the proofs."""
import ast
import pathlib

from tests._imports import imported_names

ROOT = pathlib.Path(__file__).resolve().parents[1]
DIAGNOSE = ROOT / "diagnose"
MODULES = sorted(p for p in DIAGNOSE.glob("*.py") if p.name != "__init__.py")
PROOFS = {"generate", "generate_open", "prove", "prove_open", "prove_cmd", "prove_closed"}
GENERATORS = {"generate", "generate_open"}
MAX_LINES = 60


def _diagnose_modules_used(path) -> set[str]:
    return {m.split(".")[2] for m in imported_names(path) if m.startswith("flexarm.diagnose.")}


def test_no_private_name_is_imported_across_modules():
    bad = []
    for p in MODULES:
        tree = ast.parse(p.read_text())
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("flexarm.diagnose"):
                for a in node.names:
                    if a.name.startswith("_"):
                        bad.append(f"{p.name}:{node.lineno} imports {node.module}.{a.name}")
                    elif node.module == "flexarm.diagnose":
                        aliases[a.asname or a.name] = a.name
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("flexarm.diagnose.") and a.asname:
                        aliases[a.asname] = a.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and node.attr.startswith("_")):
                bad.append(f"{p.name}:{node.lineno} uses {node.value.id}.{node.attr}")
    assert not bad, bad


def test_no_function_is_longer_than_a_screen():
    long = []
    for p in MODULES:
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_LINES:
                    long.append(f"{p.name}:{node.lineno} {node.name}: {n} lines")
    assert not long, long


def test_the_diagnosis_does_not_use_the_proofs():
    for p in MODULES:
        if p.stem in PROOFS:
            continue
        used = _diagnose_modules_used(p) & PROOFS
        assert not used, f"{p.name} imports the proof module(s) {sorted(used)}"


def test_the_generators_use_nothing_of_the_diagnosis():
    """Non-circular: a concealed effect or term goes in as the plant's physics, never through the
    search's effect library, fits or dictionary."""
    for name in GENERATORS:
        used = _diagnose_modules_used(DIAGNOSE / f"{name}.py")
        assert used <= GENERATORS, f"{name}.py imports {sorted(used - GENERATORS)}"


def test_the_named_search_does_not_import_the_open_world_search():
    """The search beyond the vocabulary extends the named one; never the other way round."""
    for name in ("search", "prune", "selector", "fitting", "selection", "model", "effects"):
        used = _diagnose_modules_used(DIAGNOSE / f"{name}.py")
        assert not used & {"open_search", "open_result", "dictionary"}, (name, used)
