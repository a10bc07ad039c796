"""The layout rules of src/mimic, read from the source itself (AST): what may import what.

* no import cycles (imports inside functions count: a lazy import is still a dependency);
* no module imports another module's ``_private`` names (``from x import _y`` or ``x._y``);
* the pipeline stages import only ``errors``, ``cutgraph`` and ``ops`` of mimic;
* ``formats/`` never imports the model;
* only ``evaluation/plot.py`` imports matplotlib.

The checker itself is tested on trees with a deliberate violation, so these tests can fail.
"""
from __future__ import annotations

import ast
import shutil
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
STAGES = ("posespace", "dynamics", "density", "segmentation", "transitions", "control", "planner")
STAGE_ALLOWED = ("mimic.errors", "mimic.cutgraph", "mimic.ops")


# --------------------------------------------------------------------------- the checker

def modules(root: Path, package: str = "mimic") -> dict[str, Path]:
    """Dotted module name → file, for every .py file of ``root/package``."""
    out = {}
    for p in sorted((root / package).rglob("*.py")):
        parts = list(p.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _is_package(name: str, mods: dict[str, Path]) -> bool:
    return name in mods and mods[name].name == "__init__.py"


def imports(name: str, path: Path, mods: dict[str, Path]) -> list[tuple[str, list[str], int]]:
    """Every import of a module: ``(target module or external top-level name, imported names, line)``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if _is_package(name, mods) else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append((a.name, [], node.lineno))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [a.name for a in node.names]
            subs = [n for n in names if f"{target}.{n}" in mods]
            for n in subs:                         # `from pkg import submodule` depends on the submodule
                out.append((f"{target}.{n}", [], node.lineno))
            rest = [n for n in names if n not in subs]
            if rest or not subs:
                out.append((target, rest, node.lineno))
    return out


def graph(root: Path) -> tuple[dict[str, set[str]], dict[str, list]]:
    mods = modules(root)
    g, raw = {}, {}
    for name, path in mods.items():
        raw[name] = imports(name, path, mods)
        g[name] = {t for t, _, _ in raw[name] if t in mods and t != name}
    return g, raw


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g.get(v, ())):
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

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def private_imports(root: Path) -> list[str]:
    """``from x import _y`` and ``x._y`` on an imported mimic module, across modules."""
    mods = modules(root)
    bad = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text())
        module_aliases = {}
        for t, names, line in imports(name, path, mods):
            if t.startswith("mimic") and t != name:
                for n in names:
                    if n.startswith("_") and not n.startswith("__"):
                        bad.append(f"{path.relative_to(root)}:{line}: imports {n} from {t}")
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level:
                for a in node.names:
                    module_aliases[a.asname or a.name] = a.name
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("mimic"):
                        module_aliases[a.asname or a.name.split(".")[0]] = a.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in module_aliases and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                bad.append(f"{path.relative_to(root)}:{node.lineno}: uses {node.value.id}.{node.attr}")
    return bad


def forbidden(root: Path) -> list[str]:
    """Breaches of the stage, formats and matplotlib rules."""
    g, raw = graph(root)
    bad = []
    for name, deps in g.items():
        if name.split(".")[-1] in STAGES and name.count(".") == 1:
            for d in sorted(deps):
                if not any(d == a or d.startswith(a + ".") for a in STAGE_ALLOWED):
                    bad.append(f"stage {name} imports {d}")
        if name.startswith("mimic.formats"):
            for d in sorted(deps):
                if d in ("mimic.model", "mimic.modelfile"):
                    bad.append(f"{name} imports {d}")
        for t, _, line in raw[name]:
            if t.split(".")[0] == "matplotlib" and name != "mimic.evaluation.plot":
                bad.append(f"{name}:{line} imports matplotlib")
    return bad


# --------------------------------------------------------------------------- the rules, on the real tree

@pytest.mark.slow
def test_no_import_cycles():
    g, _ = graph(SRC)
    assert len(g) > 40                                  # the whole tree was read
    assert cycles(g) == []


@pytest.mark.slow
def test_no_module_imports_another_modules_private_names():
    assert private_imports(SRC) == []


@pytest.mark.slow
def test_stages_formats_and_matplotlib_rules():
    g, _ = graph(SRC)
    assert {f"mimic.{s}" for s in STAGES} <= set(g)
    assert forbidden(SRC) == []


# --------------------------------------------------------------------------- the checker can fail

def copy_tree(tmp_path: Path) -> Path:
    dst = tmp_path / "src"
    shutil.copytree(SRC / "mimic", dst / "mimic", ignore=shutil.ignore_patterns("static", "data", "__pycache__"))
    return dst


def add_line(path: Path, line: str) -> None:
    path.write_text(path.read_text() + "\n\n" + line + "\n")


@pytest.mark.slow
def test_a_deliberate_cycle_is_found(tmp_path):
    root = copy_tree(tmp_path)
    add_line(root / "mimic" / "frames.py", "def _late():\n    from .model import MotionModel  # noqa")
    found = cycles(graph(root)[0])
    assert any({"mimic.frames", "mimic.model"} <= set(c) for c in found), found


def test_a_two_module_cycle_in_a_tiny_package(tmp_path):
    (tmp_path / "mimic").mkdir()
    (tmp_path / "mimic" / "__init__.py").write_text("")
    (tmp_path / "mimic" / "a.py").write_text("from . import b\n")
    (tmp_path / "mimic" / "b.py").write_text("from .a import thing\n")
    (tmp_path / "mimic" / "c.py").write_text("import mimic.a\n")
    assert cycles(graph(tmp_path)[0]) == [["mimic.a", "mimic.b"]]


@pytest.mark.parametrize("module, line, expected", [
    ("segmentation.py", "from .model import MotionModel", "stage mimic.segmentation imports mimic.model"),
    ("planner.py", "from .formats import base", "stage mimic.planner imports mimic.formats.base"),
    ("formats/c3d.py", "from ..model import MotionModel", "mimic.formats.c3d imports mimic.model"),
    ("timeline.py", "import matplotlib.pyplot as plt", "mimic.timeline:"),
])
@pytest.mark.slow
def test_a_deliberate_breach_is_found(tmp_path, module, line, expected):
    root = copy_tree(tmp_path)
    add_line(root / "mimic" / module, line)
    assert any(b.startswith(expected) for b in forbidden(root)), forbidden(root)


@pytest.mark.slow
def test_a_private_import_is_found(tmp_path):
    root = copy_tree(tmp_path)
    add_line(root / "mimic" / "model.py", "from .segmentation import _cut_points")
    add_line(root / "mimic" / "stream.py", "from . import planner\nX = planner._anything")
    bad = private_imports(root)
    assert any("imports _cut_points from mimic.segmentation" in b for b in bad)
    assert any("uses planner._anything" in b for b in bad)
