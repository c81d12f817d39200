"""The codebase's shape (the redesign's rules): no import cycles among the package's modules at import time, no
module much over 400 lines, and no function over 60 lines that does not say why in the line above it."""

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Where each installed package's modules live (pyproject.toml maps scenes/, tuning/, hardware/ into mjx_push).
PACKAGES = {
    "mjx_push": "mjx_push",
    "mjx_push.scenes": "scenes",
    "mjx_push.tuning": "tuning",
    "mjx_push.hardware": "hardware",
}
MAX_MODULE_LINES = 450  # "~400": formatting may take a module a little past it
MAX_FUNCTION_LINES = 60
#: A long function names its reason in a comment just above its ``def`` starting with this.
LONG_REASON = "# long:"


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg, folder in PACKAGES.items():
        for p in (ROOT / folder).rglob("*.py"):
            parts = list(p.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join([pkg, *parts])] = p
    return mods


def _imports(name: str, path: Path, mods: dict) -> set[str]:
    """The package modules ``name`` imports at its top level (the imports that run when it is imported)."""
    deps = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            deps |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = name.split(".")[: None if path.name == "__init__.py" else -1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join(pkg + ([base] if base else []))
            subs = [f"{base}.{a.name}" for a in node.names]
            deps |= {s for s in subs if s in mods}
            if not all(s in mods for s in subs):
                deps.add(base)
    return {d for d in deps if d in mods and d != name and not name.startswith(d + ".")}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(10000, sys.getrecursionlimit()))
    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    mods = _modules()
    graph = {name: _imports(name, path, mods) for name, path in mods.items()}
    assert sum(map(len, graph.values())) > 200  # the graph was read (a broken reader finds no cycle either)
    assert _cycles(graph) == []
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_module_and_function_lengths():
    long_modules, long_functions = [], []
    for path in _modules().values():
        text = path.read_text()
        lines = text.splitlines()
        if len(lines) > MAX_MODULE_LINES:
            long_modules.append((path.relative_to(ROOT), len(lines)))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                said = lines[first - 2].strip().startswith(LONG_REASON) if first >= 2 else False
                if n > MAX_FUNCTION_LINES and not said:
                    long_functions.append((str(path.relative_to(ROOT)), node.name, n))
    assert long_modules == []
    assert long_functions == []
