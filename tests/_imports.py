"""What a module imports, read from its source (never by importing it)."""
import ast


def imported_names(path) -> set:
    """Every module a file imports, and `module.name` for each name taken from a module."""
    tree = ast.parse(open(path, encoding="utf-8").read())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m}
