"""One direction through the house (issue 15): every ``hriml`` import points to a lower room, there is no import
circle, and a function-local import says why it is not at the module's top.

The rooms, top to bottom (README, "Layout"): apps > bench > sim > runtime > training > perception > models = robot >
data > sensing = qsr > the ground floor (``hriml/*.py``: skeleton, checks, files, kinds, tables). Rooms of one rank
do not import each other. The package's sources are parsed with ``ast``; nothing is imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import hriml

SRC = Path(hriml.__file__).parent
RANK = {"apps": 9, "bench": 8, "sim": 7, "runtime": 6, "training": 5, "perception": 4, "models": 3, "robot": 3,
        "data": 2, "sensing": 1, "qsr": 1}
PACKAGES = {"conf"}  # data, not code


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def room(module: str) -> str | None:
    """The room of ``hriml.<room>.<...>``; ``None`` for the ground floor (``hriml.<module>``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in RANK) else None


def imports(path: Path) -> list[tuple[str, int, bool]]:
    """``(imported hriml module, line, at module top)`` of every import in ``path``; ``from hriml.x import y``
    counts as ``hriml.x.y`` when ``y`` is a module of the package."""
    tree = ast.parse(path.read_text(), str(path))
    top = {id(n) for n in tree.body}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if name.split(".")[0] == "hriml" and (name in MODULES or name == "hriml"):
                found.append((name, node.lineno, id(node) in top))
    return found


FILES = sorted(p for p in SRC.rglob("*.py") if room(module_name(p)) not in PACKAGES)
MODULES = {module_name(p) for p in FILES}


def test_the_rooms_are_the_packages_directories():
    rooms = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert rooms - PACKAGES == set(RANK), "a new room needs its rank here and a line in the README's layout"


def test_every_import_points_down():
    upward = []
    for path in FILES:
        me = module_name(path)
        mine = RANK.get(room(me), 0)
        for name, line, _ in imports(path):
            theirs = room(name)
            if theirs is not None and theirs != room(me) and RANK[theirs] >= mine:
                upward.append(f"{path.relative_to(SRC.parent)}:{line} ({room(me) or 'ground floor'}) imports {name}")
    assert not upward, "imports that point up or sideways:\n" + "\n".join(upward)


def _graph() -> dict[str, set[str]]:
    graph = {m: set() for m in MODULES}
    for path in FILES:
        me = module_name(path)
        for name, _, _ in imports(path):
            if name != me:
                graph[me].add(name)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    assert _cycles(_graph()) == []


def test_the_circle_finder_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_function_local_imports_say_why():
    """Imports inside functions only for optional heavy dependencies, each with a one-line reason on its line."""
    silent = []
    for path in FILES:
        lines = path.read_text().splitlines()
        tree = ast.parse("\n".join(lines), str(path))
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in top:
                if isinstance(node, ast.ImportFrom) and node.module == "__future__":
                    continue
                text = lines[node.end_lineno - 1]
                if "#" not in text:
                    silent.append(f"{path.relative_to(SRC.parent)}:{node.lineno}: {lines[node.lineno - 1].strip()}")
    assert not silent, "function-local imports without a reason:\n" + "\n".join(silent)


@pytest.mark.parametrize("module, expected", [("hriml.apps.train", "apps"), ("hriml.skeleton", None),
                                              ("hriml.sim", "sim"), ("hriml", None)])
def test_room_of_a_module(module, expected):
    assert room(module) == expected


def test_ci_runs_the_readmes_test_command_with_the_lint_floor():
    """.ci/run calls the README's test command verbatim, and that command lints before it tests."""
    root = SRC.parent.parent
    readme, ci = (root / "README.md").read_text(), (root / ".ci" / "run").read_text()
    command = next(line for line in readme.splitlines() if '-e ".[test]"' in line)
    assert command.split("&& pip ", 1)[1] in ci
    assert command.index("ruff check src tests") < command.index("python -m pytest")
