"""The layers import one way, read from the source (every import statement, top level or inside a function).

    protocol, models   import nothing of the repository but themselves
    firmware_sim       protocol, models
    host               protocol, models; the composition roots (the CLI, campaigns of embedded runs) also
                       firmware_sim; only the CLI's ``vsbench hil`` command imports hil
    hil                anything

and no two modules import each other at module level, directly or through others (a cycle).
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("protocol", "models", "firmware_sim", "host", "hil")
ALLOWED = {
    "protocol": {"protocol"},
    "models": {"models"},
    "firmware_sim": {"firmware_sim", "protocol", "models"},
    "host": {"host", "protocol", "models"},
    "hil": set(PACKAGES),
}
COMPOSITION_ROOTS = ("host.cli.", "host.campaign.")   # may also start the simulator in-process
HIL_IMPORTERS = ("host.cli.cmd_hil",)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, module: str):
    """(imported repository module, at module level?) for every import statement of ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    top = {id(node) for node in tree.body}
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                # "from . import kernels" imports the submodule base.kernels
                names = [f"{base}.{node.module}"] if node.module else [f"{base}.{a.name}" for a in node.names]
            else:
                names = [node.module or ""]
        else:
            continue
        for name in names:
            if name.split(".")[0] in PACKAGES:
                yield name, id(node) in top


def _library_modules():
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if path.name.startswith("test_") or path.name == "conftest.py":
                continue
            yield path, _module_name(path)


def test_every_import_follows_the_layers():
    wrong = []
    for path, module in _library_modules():
        layer = module.split(".")[0]
        for target, _ in _imports(path, module):
            to = target.split(".")[0]
            if to in ALLOWED[layer]:
                continue
            if layer == "host" and to == "firmware_sim" and module.startswith(COMPOSITION_ROOTS):
                continue
            if layer == "host" and to == "hil" and module in HIL_IMPORTERS:
                continue
            wrong.append(f"{path.relative_to(ROOT)}: {module} imports {target}")
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_no_import_cycle_at_module_level():
    modules = {module: path for path, module in _library_modules()}
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        deps = set()
        for target, at_top in _imports(path, module):
            if not at_top:
                continue
            while target and target not in modules:   # "from pkg.mod import name" -> pkg.mod
                target = target.rpartition(".")[0]
            if target and target != module:
                deps.add(target)
        graph[module] = deps
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                cycles.append(" -> ".join(stack[stack.index(dep):] + [dep]))
            elif dep not in state:
                visit(dep)
        stack.pop()
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module)
    assert not cycles, "module-level import cycles:\n" + "\n".join(cycles)
