"""The layout is the architecture: imports only go down the layers, no cycles, no private names
taken from another module.

    base (repro, errors, paths, tomlfile, behaviour, files) < sim < rl < harness < analysis < cli, bench
"""

import ast
from pathlib import Path

import pytest

from repro.paths import PACKAGE_DIR

LAYERS = {"sim": 1, "rl": 2, "harness": 3, "analysis": 4}
TOP = {"repro.cli": 5, "repro.bench": 5}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> int:
    if module in TOP:
        return TOP[module]
    parts = module.split(".")
    return LAYERS.get(parts[1], 0) if len(parts) > 1 else 0


def imports(path: Path) -> list[tuple[str, list[str], bool]]:
    """(module, names, at module level) of every `import repro...` / `from repro... import ...`."""
    tree = ast.parse(path.read_text())
    top_level = {id(node) for node in tree.body}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "repro":
            found.append((node.module, [a.name for a in node.names], id(node) in top_level))
        elif isinstance(node, ast.Import):
            found += [(a.name, [], id(node) in top_level) for a in node.names if a.name.split(".")[0] == "repro"]
    return found


MODULES = {module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py"))}


def _target(module: str, name: str) -> str:
    """`from repro.sim import env` imports the module repro.sim.env; `from repro.sim.env import X` a name."""
    return f"{module}.{name}" if f"{module}.{name}" in MODULES else module


@pytest.mark.parametrize("module", sorted(MODULES))
def test_a_module_imports_only_its_own_layer_or_below(module: str) -> None:
    for imported, names, _ in imports(MODULES[module]):
        for target in [_target(imported, n) for n in names] or [imported]:
            assert layer(target) <= layer(module), f"{module} (layer {layer(module)}) imports {target} (layer {layer(target)})"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_takes_a_private_name_of_another(module: str) -> None:
    for imported, names, _ in imports(MODULES[module]):
        private = [n for n in names if n.startswith("_") and _target(imported, n) == imported]
        assert not private, f"{module} imports {private} from {imported}"


def _imports_by_name(path: Path) -> list[int]:
    """Lines of importlib.import_module(...) / __import__(...) calls: imports the tests above cannot see."""
    calls = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if name in ("import_module", "__import__"):
                calls.append(node.lineno)
    return calls


# the import hook that maps module paths before the layers to today's (repro.train -> repro.rl.train)
BY_NAME_ALLOWED = {"repro": 1}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_import_is_a_statement_the_layer_checks_see(module: str) -> None:
    """A module imported by a string (importlib) escapes the layer and cycle checks; the command's
    handlers import theirs with `from repro... import` inside the function, which they do see."""
    assert len(_imports_by_name(MODULES[module])) == BY_NAME_ALLOWED.get(module, 0), module


def test_the_layer_checks_see_the_imports_inside_the_cli_handlers() -> None:
    """The handlers' imports (inside functions) are found, and they reach the analysis layer."""
    inside = [(imported, names) for imported, names, top in imports(MODULES["repro.cli"]) if not top]
    assert ("repro.analysis", ["plots"]) in inside and ("repro.harness.listing", ["figure_lines"]) in inside
    assert all(layer(_target(imported, n)) <= layer("repro.cli") for imported, names in inside for n in names)


def test_module_level_imports_form_no_cycle() -> None:
    graph = {m: {t for imp, names, top in imports(p) if top for t in ([_target(imp, n) for n in names] or [imp])
                 if t in MODULES and t != m} for m, p in MODULES.items()}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in graph[node]:
            assert state.get(nxt) != 1, f"import cycle: {' -> '.join(trail + [node, nxt])}"
            if nxt not in state:
                visit(nxt, trail + [node])
        state[node] = 2

    for module in graph:
        if module not in state:
            visit(module, [])


def test_the_layer_table_names_every_subpackage() -> None:
    subpackages = {p.parent.name for p in PACKAGE_DIR.glob("*/__init__.py")}
    assert subpackages == set(LAYERS)
