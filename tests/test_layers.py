"""The layers of ``sgpredict/`` (docs/architecture.md): no module imports a higher layer.

Every import of every module is read with :mod:`ast`, imports inside functions included
(a lazy import is still a dependency).
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "sgpredict"

#: Layer of each top-level module or package of sgpredict, lowest first. A module may import
#: its own package and lower layers; packages of the same layer do not import each other.
LAYERS: list[set[str]] = [
    {"errors", "vocab"},
    {"geometry", "models", "diffusion"},
    {"schema"},
    {"io", "schema_export"},
    {"resources"},
    {"checkpoints"},
    {"data"},
    {"train"},
    {"rooms", "objects", "baselines"},
    {"pipeline"},
    {"render"},
    {"metrics", "query"},
    {"api", "batch"},
    {"cli"},
]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}

#: Module import cycles tolerated (none): an entry would excuse only that one cycle.
ALLOWED_CYCLES: set[frozenset[str]] = set()


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """The sgpredict modules ``path`` imports (absolute names; ``from X import y`` gives
    ``X.y`` when that is a module, else ``X``)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "sgpredict"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "sgpredict":
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.add(sub if _is_module(sub) else target)
    return found


def _is_module(name: str) -> bool:
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def top(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


def graph() -> dict[str, set[str]]:
    return {module_name(p): imports(p) for p in sorted(PACKAGE.rglob("*.py"))}


def test_every_top_level_module_has_a_layer():
    modules = [p for p in PACKAGE.glob("*.py") if p.stem != "__init__"]
    packages = [p for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()]
    names = {p.stem for p in modules} | {p.name for p in packages}
    assert names - set(RANK) == set(), "give the new module a layer in LAYERS"


def test_no_module_imports_a_higher_layer():
    bad = []
    for mod, targets in graph().items():
        here = top(mod)
        for target in targets:
            there = top(target)
            if not here or not there or here == there:
                continue
            if RANK[there] >= RANK[here]:
                bad.append(f"{mod} imports {target} ({there} is not below {here})")
    assert not bad, "\n".join(sorted(bad))


def _cycles(edges: dict[str, set[str]]) -> set[frozenset[str]]:
    """Pairs of modules that import each other, directly or through others (strongly
    connected components of two or more modules, as sets)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: set[frozenset[str]] = set()
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.add(frozenset(comp))

    for v in list(edges):
        if v not in index:
            visit(v)
    return out


def _module_edges() -> dict[str, set[str]]:
    g = graph()
    # a package's __init__ re-exporting its modules is not a dependency of those modules
    return {m: {t for t in ts if t in g and not m.startswith(t + ".")} for m, ts in g.items()}


def test_no_import_cycles_between_modules():
    cycles = _cycles(_module_edges()) - ALLOWED_CYCLES
    assert not cycles, [sorted(c) for c in cycles]


def test_imports_inside_functions_count():
    # the pipeline loads its predictors lazily, inside methods
    found = imports(PACKAGE / "pipeline.py")
    assert {"sgpredict.rooms.predictor", "sgpredict.objects.predictor"} <= found
    assert "sgpredict.rooms.completer" in found  # (under TYPE_CHECKING)
