"""The project's import graph, read from the code (``ast``): which module imports which, at module
level or inside a function, and the package-level diagram docs/architecture.md shows.

``python tests/import_graph.py`` prints that diagram (mermaid), ``--write`` puts it into
docs/architecture.md in place of the one there; ``tests/test_import_graph.py``
checks that the graph has no cycle, that a function imports a project module only to defer a heavy
optional library, and that the diagram in the docs is the one the code draws.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hddpg", "sim_bridge", "trainer", "export", "policy_server", "deploy", "viewer", "benches")
HEAVY = {
    "torch": "training only: the robot computer has no torch",
    "mujoco": "the simulator's engine: the trainer and the server run without it",
    "gymnasium": "the training environment's base: a serving install has none",
    "skfmm": "the training's geodesic fields only (the train extra)",
    "PIL": "pictures and PNG maps only (the sim and train extras)",
    "onnx": "export and bundle-to-torch only",
    "onnxruntime": "serving and evaluation of bundles only",
    "matplotlib": "pictures only",
    "scipy": "0.8 s to import (ndimage): the command line's parser, built for every command, must not pay it",
    "mcap": "recordings only (the record extra)",
    "foxglove": "the live view only (the view extra)",
}
"""Libraries a function may defer by importing the project module that pulls them, with the reason."""


@dataclass(frozen=True)
class Import:
    """One import statement's target: a project module or an outside library's top name."""

    target: str
    line: int
    local: bool
    """Inside a function (else at module level, ``if TYPE_CHECKING`` blocks excluded)."""


@dataclass
class Module:
    name: str
    path: Path
    imports: list[Import] = field(default_factory=list)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_modules() -> dict[str, Module]:
    """Every module of the project's packages, with its imports."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            modules[module_name(path)] = Module(module_name(path), path)
    for module in modules.values():
        module.imports = list(_imports(module, modules))
    return modules


def _imports(module: Module, modules: dict[str, Module]):
    tree = ast.parse(module.path.read_text(), str(module.path))
    package = module.name if module.path.name == "__init__.py" else module.name.rpartition(".")[0]
    for node, local in _statements(tree.body, local=False):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(_resolve(alias.name, modules), node.lineno, local)
            continue
        base = node.module or ""
        if node.level:
            anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
            base = ".".join([*anchor, *([base] if base else [])])
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            yield Import(sub if sub in modules else _resolve(base, modules), node.lineno, local)


def _statements(body: list[ast.stmt], local: bool):
    """Import statements under ``body``, whether each is inside a function."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node, local
        elif isinstance(node, ast.If) and _type_checking(node.test):
            yield from _statements(node.orelse, local)
        else:
            inner = local or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            for child in ast.iter_child_nodes(node):
                if isinstance(child, ast.stmt):
                    yield from _statements([child], inner)
                elif isinstance(child, ast.excepthandler):
                    yield from _statements(child.body, inner)


def _type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _resolve(name: str, modules: dict[str, Module]) -> str:
    """The project module ``name`` names (itself or its nearest package), else its top name."""
    parts = name.split(".")
    if parts[0] not in PACKAGES:
        return parts[0]
    while parts and ".".join(parts) not in modules:
        parts.pop()
    return ".".join(parts) or name


def edges(modules: dict[str, Module], *, local: bool = True) -> dict[str, set[str]]:
    """Module -> the project modules it imports (function-local imports too unless ``local`` is False)."""
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for module in modules.values():
        for imp in module.imports:
            if imp.target in modules and imp.target != module.name and (local or not imp.local):
                graph[module.name].add(imp.target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))
    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def heavy_libraries(modules: dict[str, Module], name: str) -> set[str]:
    """The heavy libraries importing module ``name`` loads (its module-level imports, transitively)."""
    graph = edges(modules, local=False)
    seen, todo = {name}, [name]
    while todo:
        for nxt in graph[todo.pop()] - seen:
            seen.add(nxt)
            todo.append(nxt)
    return {imp.target for m in seen for imp in modules[m].imports if not imp.local and imp.target in HEAVY}


def deferring_imports(modules: dict[str, Module]) -> list[str]:
    """Function-local imports of project modules that defer no heavy library the importer does not
    load already: each should be a module-level import (or the code belongs elsewhere)."""
    bad = []
    for module in modules.values():
        loaded = heavy_libraries(modules, module.name)
        for imp in module.imports:
            if imp.local and imp.target in modules and not heavy_libraries(modules, imp.target) - loaded:
                bad.append(f"{module.path.relative_to(ROOT)}:{imp.line} imports {imp.target} inside a function")
    return bad


def package_graph(modules: dict[str, Module]) -> dict[str, set[str]]:
    """Package (``trainer.algos``, ``hddpg``, ...) -> the packages its modules import."""
    def package(name: str) -> str:
        parts = name.split(".")
        return ".".join(parts[:2]) if parts[0] == "trainer" and len(parts) > 2 else parts[0]

    graph: dict[str, set[str]] = {}
    for source, targets in edges(modules).items():
        graph.setdefault(package(source), set()).update(package(t) for t in targets)
    for source, targets in graph.items():
        targets.discard(source)
    return graph


EVERYONE = {"hddpg": "hddpg/", "trainer": "trainer.config"}
"""Packages the diagram leaves the edges into out: nearly every package imports them."""


def mermaid(graph: dict[str, set[str]]) -> str:
    """The package graph as a mermaid flowchart, one line per edge, sorted; edges into
    :data:`EVERYONE` left out."""
    def node(name: str) -> str:
        return name.replace(".", "_")

    lines = ["flowchart TB"]
    lines += [f"    {node(p)}[\"{EVERYONE.get(p, p)}\"]" for p in sorted(graph) if p not in EVERYONE]
    lines += [f"    {node(a)} --> {node(b)}" for a in sorted(graph) for b in sorted(graph[a] - set(EVERYONE))
              if a not in EVERYONE]
    return "\n".join(lines)


DOC = ROOT / "docs" / "architecture.md"
MARK = "<!-- import-graph: python tests/import_graph.py -->\n```mermaid\n"


def drawn_in_doc() -> str | None:
    """The diagram docs/architecture.md shows under its mark (None without one)."""
    text = DOC.read_text()
    start = text.find(MARK)
    if start < 0:
        return None
    body = start + len(MARK)
    return text[body:text.index("\n```", body)]


def write_doc() -> None:
    """Replace the diagram under the mark in docs/architecture.md with the code's."""
    text, old = DOC.read_text(), drawn_in_doc()
    if old is None:
        raise SystemExit(f"{DOC}: no '{MARK.splitlines()[0]}' mark to write the diagram under")
    DOC.write_text(text.replace(MARK + old, MARK + mermaid(package_graph(project_modules())), 1))


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        write_doc()
    else:
        print(mermaid(package_graph(project_modules())))
