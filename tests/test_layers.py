"""The floor plan holds: the server's layers import downwards only, and no module imports itself in a loop.

Every import counts, the ones inside functions too (a lazy import that closes a loop is still a
loop: it only hides it until the function runs). Imports under `if TYPE_CHECKING:` do not run and
are left out.

Layers, top to bottom (README "Where things are"):
  server.cli, server.testing        commands and test helpers: may import anything
  server.api                        HTTP: the app factory, routers, dependencies, headers, key-press routes
  server.services                   the domain: episodes, sessions, studies, admin, scenes, steps, jobs
  server.schemas                    the request and response shapes both layers above speak
  server.core                       infrastructure: database, migrations, settings, caches, limits, logs
  vsearch_core, studies             the library: never imports the server or the web UI
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("vsearch_core", "server", "studies", "webui")

# what each layer may not import (by module prefix)
FORBIDDEN = {
    "server.core": ("server.api", "server.services", "server.schemas", "server.cli", "server.testing"),
    "server.schemas": ("server.api", "server.services", "server.cli", "server.testing"),
    "server.services": ("server.api", "server.cli", "server.testing"),
    "server.api": ("server.cli", "server.testing"),
    "vsearch_core": ("server", "webui"),
    "studies": ("server", "webui"),
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def all_modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in (REPO / package).rglob("*.py"):
            if "migrations/versions" not in path.as_posix():  # run by Alembic, never imported
                found[module_name(path)] = path
    return found


def _type_checking_lines(tree: ast.AST) -> set[int]:
    lines = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules that `name` imports, anywhere in its file."""
    tree = ast.parse(path.read_text())
    skip = _type_checking_lines(tree)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets = set()
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip:
            continue
        if isinstance(node, ast.Import):
            targets.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:  # `from pkg import module` imports the module
                sub = f"{source}.{alias.name}"
                targets.add(sub if sub in modules else source)
    return {t for t in targets if t in modules and t != name}


def import_graph() -> dict[str, set[str]]:
    modules = all_modules()
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_analysis_sees_a_loop_and_a_lazy_import():
    # the checker itself: a two-module loop is found, and so is a function-level import
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    graph = import_graph()
    assert "server.core.db" in graph["server.api.main"]
    lazy = [name for name, path in all_modules().items() if name == "server.cli"]
    assert lazy and "server.api.main" in graph["server.cli"]  # imported inside its commands only


def test_no_module_imports_itself_in_a_loop():
    assert cycles(import_graph()) == []


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_each_layer_imports_only_downwards(layer):
    graph = import_graph()
    wrong = sorted(
        f"{name} imports {target}"
        for name, targets in graph.items() if name == layer or name.startswith(layer + ".")
        for target in targets
        if any(target == f or target.startswith(f + ".") for f in FORBIDDEN[layer])
    )
    assert wrong == []


def test_services_never_see_a_request():
    # the services and the infrastructure take plain values (is_admin: bool, a client key), return
    # plain values (PNG bytes, rows) and raise domain errors (server.core.errors): no HTTP in them
    http = ("fastapi", "starlette.requests", "starlette.responses", "starlette.exceptions")
    offenders = []
    for name, path in all_modules().items():
        if not (name.startswith("server.services") or name.startswith("server.core")):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            modules = ([a.name for a in node.names] if isinstance(node, ast.Import)
                       else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f"{name} imports {m}" for m in modules if m.split(".")[0] == "fastapi" or m in http]
            if isinstance(node, ast.Name) and node.id in ("Request", "HTTPException", "Response"):
                offenders.append(f"{name} uses {node.id}")
    assert offenders == []
