"""The diagnosis package's own rules, read from its sources (never by importing them): modules
talk through public names, functions stay short, and the proofs stay apart from the search.

The proofs (the generators, `prove`, `prove --open-world`, `prove --closed-loop` and their
command) check the search from outside, from their own package `flexarm.diagnose.proofs`
(diagnose/proofs/): the generators may not use the diagnosis (non-circular), and nothing of the
diagnosis may use the proofs. The boundary is the package: a test here fails if a proof module
sits in diagnose/ or a diagnosis module in diagnose/proofs/."""
import ast

from tests.support import REPO, imported_names

ROOT = REPO
DIAGNOSE = ROOT / "diagnose"
PROOFS_DIR = DIAGNOSE / "proofs"
# the diagnosis itself (the search, its result and presentation) and the proofs of it
MODULES = sorted(p for p in DIAGNOSE.glob("*.py") if p.name != "__init__.py")
PROOF_MODULES = sorted(p for p in PROOFS_DIR.glob("*.py") if p.name != "__init__.py")
PROOFS = {"generate", "generate_open", "prove", "prove_open", "prove_cmd", "prove_closed", "anchor_operon"}
GENERATORS = {"generate", "generate_open"}
MAX_LINES = 60


def _diagnose_modules_used(path) -> set[str]:
    """The modules of flexarm.diagnose a file imports, as `search`, `proofs.generate`, `proofs`
    (`from flexarm.diagnose import proofs` and `from flexarm.diagnose.proofs import prove` both
    count as the proofs: the latter also as `proofs.prove`)."""
    used = set()
    for m in imported_names(path):
        if m.startswith("flexarm.diagnose."):
            parts = m.split(".")[2:]
            used.add(parts[0])
            if parts[0] == "proofs" and len(parts) > 1:
                used.add(f"proofs.{parts[1]}")
    return used


def _uses_the_proofs(path) -> bool:
    return "proofs" in _diagnose_modules_used(path)


def test_no_private_name_is_imported_across_modules():
    bad = []
    for p in MODULES + PROOF_MODULES:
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
    for p in MODULES + PROOF_MODULES:
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_LINES:
                    long.append(f"{p.name}:{node.lineno} {node.name}: {n} lines")
    assert not long, long


def test_the_proofs_are_their_own_package():
    """Every proof module in diagnose/proofs/, no proof module left in diagnose/ (where the
    boundary test below would not see it as a proof)."""
    assert {p.stem for p in PROOF_MODULES} == PROOFS
    assert not {p.stem for p in MODULES} & PROOFS


def test_the_diagnosis_does_not_use_the_proofs():
    assert MODULES and all(p.parent == DIAGNOSE for p in MODULES)
    users = [p.name for p in MODULES if _uses_the_proofs(p)]
    assert not users, f"diagnosis modules importing flexarm.diagnose.proofs: {users}"
    assert not _uses_the_proofs(DIAGNOSE / "__init__.py")


def test_the_generators_use_nothing_of_the_diagnosis():
    """Non-circular: a concealed effect or term goes in as the plant's physics, never through the
    search's effect library, fits or dictionary; a generator may use only the other generator."""
    allowed = {"proofs", *(f"proofs.{g}" for g in GENERATORS)}
    for name in GENERATORS:
        used = _diagnose_modules_used(PROOFS_DIR / f"{name}.py")
        assert used <= allowed, f"proofs/{name}.py imports {sorted(used - allowed)}"


def test_the_boundary_check_sees_an_import_of_the_proofs(tmp_path):
    """The checks above read imports in every spelling a module could use."""
    for line in ("from flexarm.diagnose.proofs import prove", "from flexarm.diagnose import proofs",
                 "import flexarm.diagnose.proofs.generate as G", "from flexarm.diagnose.proofs.prove import plan"):
        f = tmp_path / "m.py"
        f.write_text(f"def f():\n    {line}\n")
        assert _uses_the_proofs(f), line
    f.write_text("from flexarm.diagnose.search import run\nfrom flexarm.diagnose import fitting\n")
    assert not _uses_the_proofs(f)


def test_the_named_search_does_not_import_the_open_world_search():
    """The search beyond the vocabulary extends the named one; never the other way round."""
    for name in ("search", "selector", "fitting", "selection", "model", "effects"):
        used = _diagnose_modules_used(DIAGNOSE / f"{name}.py")
        assert not used & {"open_search", "open_result", "dictionary"}, (name, used)


PRESENTATION = ("summary", "report", "plot", "improved")


def test_the_presentation_reads_only_the_diagnosis():
    """Summary, report, plot and the --improved writer read the frozen Diagnosis
    (flexarm.diagnose.result) alone: no module of the search, no `.search` of the result, and no
    finding told apart by which keys it has (`"quantity" in f`): its type says what it is."""
    for name in PRESENTATION:
        path = DIAGNOSE / f"{name}.py"
        used = _diagnose_modules_used(path)
        assert used <= {"result"}, f"{name}.py imports {sorted(used - {'result'})}"
        for node in ast.walk(ast.parse(path.read_text())):
            assert not (isinstance(node, ast.Attribute) and node.attr == "search"), f"{name}.py:{node.lineno} .search"
            if isinstance(node, ast.Compare) and isinstance(node.left, ast.Constant) and isinstance(node.left.value, str):
                assert not any(isinstance(op, (ast.In, ast.NotIn)) for op in node.ops), \
                    f"{name}.py:{node.lineno} tells something apart by a key"
