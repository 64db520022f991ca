"""The package's layers, read from its source: no import loops (lazy imports inside functions
included), nothing outside ``cli/`` imports ``cli/``, and no private name is imported from
another package.  Each check reports the offending modules by name."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def _modules() -> dict[str, tuple[Path, bool]]:
    """``{dotted name: (file, is a package's __init__)}`` of every module of nnsmc."""
    out = {}
    for f in (SRC / "nnsmc").rglob("*.py"):
        parts = list(f.relative_to(SRC).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (f, is_pkg)
    return out


MODULES = _modules()


def _imports(name: str) -> list[tuple[str, str]]:
    """``(imported module, imported name or "")`` of every import in module ``name``, at any depth."""
    path, is_pkg = MODULES[name]
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(a.name, "") for a in node.names if a.name.split(".")[0] == "nnsmc"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").split(".")[0] == "nnsmc":
                target = node.module
            else:
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                found.append((sub, "") if sub in MODULES else (target, a.name))
        elif _imports_a_submodule_by_name(node):  # importlib.import_module(f"{__name__}.{...}"): any of them
            found += [(m, "") for m in MODULES if m.rsplit(".", 1)[0] == name]
    return found


def _imports_a_submodule_by_name(node: ast.AST) -> bool:
    """``import_module(f"{__name__}.…")``: a package loading one of its own modules by a name it computes."""
    if not (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.JoinedStr)):
        return False
    func = node.func
    if not (isinstance(func, ast.Attribute) and func.attr == "import_module"
            or isinstance(func, ast.Name) and func.id == "import_module"):
        return False
    head = node.args[0].values[0] if node.args[0].values else None
    return isinstance(head, ast.FormattedValue) and isinstance(head.value, ast.Name) and head.value.id == "__name__"


def _graph() -> dict[str, set[str]]:
    return {m: {t for t, _ in _imports(m) if t in MODULES and t != m} for m in MODULES}


def _loops(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    loops = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        loops.append(sorted(comp))
    return loops


def test_the_loop_finder_finds_a_loop():
    assert _loops({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _loops({"a": {"b"}, "b": set()}) == []
    assert len(MODULES) > 80 and "nnsmc.report.video.frames" in MODULES


def test_no_module_imports_itself_through_others():
    loops = _loops(_graph())
    assert not loops, "import loops (lazy imports count): " + "; ".join(" <-> ".join(c) for c in loops)


def test_nothing_outside_the_cli_imports_it():
    bad = [(m, t) for m, ts in _graph().items() for t in ts
           if t.startswith("nnsmc.cli") and not m.startswith("nnsmc.cli") and m != "nnsmc.__main__"]
    assert not bad, bad


def test_no_private_name_is_imported_from_another_package():
    def package(module: str) -> str:
        return module if MODULES[module][1] else module.rsplit(".", 1)[0]

    bad = []
    for m in MODULES:
        for target, name in _imports(m):
            private = name.startswith("_") and not name.startswith("__")
            private_module = target.rsplit(".", 1)[-1].startswith("_") and not target.endswith("__")
            if target in MODULES and (private or private_module) and package(target) != package(m):
                bad.append(f"{m} imports {target}{'.' + name if name else ''}")
    assert not bad, bad


def test_the_version_is_pyprojects():
    from nnsmc.versions import VERSION

    project = tomllib.loads((SRC.parent / "pyproject.toml").read_text())["project"]
    assert project["version"] == VERSION


def test_a_module_loaded_by_a_computed_name_counts_as_imported():
    # systems.System.mod loads its modules with importlib.import_module(f"{__name__}.{...}"): the loop
    # check sees an edge to each of them (it missed nnsmc.model -> systems -> systems.cartpole -> model)
    graph = _graph()
    assert {"nnsmc.systems.crane", "nnsmc.systems.cartpole"} <= graph["nnsmc.systems"]
    assert "nnsmc.report.video.frames" in graph["nnsmc.report.video"]
