"""No import cycle in mjquad: every module imports alone in a fresh interpreter, and the graph of
module-level imports between mjquad's modules is acyclic. The command line is the top of the
graph: no module imports ``mjquad.cli``, and only ``mjquad.cli`` knows argparse.

The graph is read with :mod:`ast` from the source (a statement at a module's top level, inside
``try``/``if``/``with`` blocks too, but not under ``if TYPE_CHECKING:``); ``from P import N``
counts as an import of the module ``P.N`` when that is one of mjquad's modules, else of ``P``.
"""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "mjquad"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _module_level(body: list[ast.stmt]):
    """The import statements executed when the module is imported (not those in functions)."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If):
            if not _is_type_checking(node.test):
                yield from _module_level(node.body)
            yield from _module_level(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody, *(h.body for h in node.handlers)):
                yield from _module_level(block)
        elif isinstance(node, ast.With):
            yield from _module_level(node.body)


def _every_level(tree: ast.Module):
    """Every import statement: at module level, in functions and methods (the function-local
    ones) and under ``if TYPE_CHECKING:`` too (a type-only import is a dependency all the same).
    """
    return [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]


def _targets(name: str, node: ast.Import | ast.ImportFrom) -> set[str]:
    """mjquad modules an import statement of module ``name`` imports."""
    if isinstance(node, ast.Import):
        return {a.name for a in node.names if a.name in MODULES}
    base = node.module or ""
    if node.level:  # relative: from the module's package
        pkg = name.split(".") if MODULES[name].name == "__init__.py" else name.split(".")[:-1]
        pkg = pkg[: len(pkg) - node.level + 1]
        base = ".".join(pkg + ([node.module] if node.module else []))
    out = set()
    for a in node.names:
        full = f"{base}.{a.name}"
        if full in MODULES:
            out.add(full)
        elif base in MODULES:
            out.add(base)
    return out


def import_graph(all_levels: bool = False) -> dict[str, set[str]]:
    """Module → the mjquad modules it imports at module level (``all_levels``: anywhere)."""
    graph = {}
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        nodes = _every_level(tree) if all_levels else _module_level(tree.body)
        graph[name] = set().union(*(_targets(name, n) for n in nodes)) - {name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of the graph (its modules, the first repeated at the end), or []."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(n: str) -> list[str]:
        state[n] = 1
        path.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return path[path.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        path.pop()
        state[n] = 2
        return []

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return []


def test_the_cycle_finder_finds_cycles():
    """The check can fail: a cycle of three, and one through a package's __init__."""
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"p": {"p.x"}, "p.x": {"p"}}) == ["p", "p.x", "p"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) == []


def test_imports_are_acyclic_at_every_level():
    """Function-local and type-only imports count: a cycle hidden inside a function is still a cycle."""
    graph = import_graph(all_levels=True)
    assert len(graph) > 30 and "mjquad.campaign.runner" in graph  # every module was read
    assert "mjquad.campaign.spec" in graph["mjquad.campaign.rundir"]  # and its imports
    assert find_cycle(graph) == []


def test_the_command_line_is_the_top_of_the_graph():
    """Nothing imports mjquad.cli, at any level; only mjquad.cli imports argparse."""
    graph = import_graph(all_levels=True)
    assert [m for m, deps in graph.items() if "mjquad.cli" in deps] == []
    users = []
    for name, path in MODULES.items():
        for n in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(n, ast.Import) and any(a.name == "argparse" for a in n.names) or (
                    isinstance(n, ast.ImportFrom) and n.module == "argparse"):
                users.append(name)
    assert users == ["mjquad.cli"]


#: Third-party packages a forked child finds already imported (what every mjquad module would
#: import again, at 0.5-2 s per interpreter): the children differ from fresh interpreters only in
#: these, never in an mjquad module.
PRELOADED = ("numpy", "scipy.linalg", "scipy.sparse", "scipy.optimize", "mujoco", "dm_control.mjcf", "matplotlib.pyplot",
             "osqp", "daqp", "threadpoolctl", "gymnasium", "imageio.v3", "mediapy", "jinja2", "tomli_w", "tqdm")

#: The driver, run in a fresh interpreter: the third-party packages, then one forked child per
#: mjquad module, each importing that module alone into a process where no mjquad module is loaded.
_DRIVER = """
import importlib, json, os, sys, traceback
os.environ.setdefault("MPLBACKEND", "Agg")
for p in PRELOADED:
    try:
        importlib.import_module(p)
    except Exception:
        pass
assert not [m for m in sys.modules if m == "mjquad" or m.startswith("mjquad.")], "mjquad loaded before the children"
failed = {}
for name in NAMES:
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        try:
            importlib.import_module(name)
            code = 0
        except BaseException as e:
            os.write(w, (type(e).__name__ + ": " + str(e)).splitlines()[0].encode() if str(e) else type(e).__name__.encode())
            code = 1
        os._exit(code)
    os.close(w)
    msg = os.read(r, 4096).decode()
    os.close(r)
    _, status = os.waitpid(pid, 0)
    if status:
        failed[name] = msg or f"exit status {status}"
print(json.dumps(failed))
"""


def test_every_module_imports_alone_in_a_fresh_interpreter():
    """Each module imports by itself: no mjquad module relies on another having been imported
    first. One interpreter imports the third-party packages (:data:`PRELOADED`), then forks a
    child per module, so every child starts with no mjquad module loaded, as a fresh interpreter
    does, without paying for numpy and mujoco again each time.
    """
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="egl")
    code = f"PRELOADED = {PRELOADED!r}\nNAMES = {sorted(MODULES)!r}\n" + _DRIVER
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout.strip().splitlines()[-1]) == {}


def test_the_import_check_finds_a_module_that_needs_another_first(tmp_path):
    """The check can fail: ``pkg.c`` works after ``pkg.a`` (which loads ``pkg.b``), not alone."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "b.py").write_text("X = 1\n")
    (pkg / "a.py").write_text("import pkg.b\n")
    (pkg / "c.py").write_text("import pkg\nvalue = pkg.b.X\n")  # works only once something imported pkg.b
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    code = "PRELOADED = ()\nNAMES = ['pkg.a', 'pkg.c']\n" + _DRIVER.replace("m == \"mjquad\" or m.startswith(\"mjquad.\")", "m == \"pkg\"")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    failed = json.loads(r.stdout.strip().splitlines()[-1])
    assert list(failed) == ["pkg.c"] and "AttributeError" in failed["pkg.c"]


@pytest.mark.parametrize("name", ["mjquad.campaign.spec", "mjquad.campaign.tables"])
def test_a_leaf_of_the_campaign_does_not_need_the_simulator(name):
    """The campaign's data modules import without flying anything: no mjquad.simulation.simulation at module level."""
    graph = import_graph()
    seen, todo = set(), [name]
    while todo:
        for m in graph[todo.pop()]:
            if m not in seen:
                seen.add(m)
                todo.append(m)
    assert "mjquad.simulation.simulation" not in seen and "mjquad.flight.runner" not in seen


#: The layers, bottom up (docs/architecture.md): a module imports its own layer and the layers
#: below it, never one above. A prefix names a package and everything in it; the longest wins.
LAYERS = (
    ("foundation", ("mjquad", "mjquad.errors", "mjquad.files", "mjquad.gl", "mjquad.version")),
    ("scenario", ("mjquad.scenario",)),
    ("reference", ("mjquad.reference",)),
    ("model", ("mjquad.model",)),
    ("dynamics", ("mjquad.dynamics",)),
    ("control", ("mjquad.control",)),
    ("simulation", ("mjquad.simulation",)),
    ("output", ("mjquad.figures", "mjquad.video")),
    ("flight", ("mjquad.flight",)),
    ("front", ("mjquad.campaign", "mjquad.envs", "mjquad.cli")),
)
#: What the figures and the video may import besides themselves: they draw a log (handed to them
#: as data) and the scenario it flew, so nothing of the model, the controllers or the loop.
OUTPUT_MAY_IMPORT = ("foundation", "scenario")


def layer_of(module: str) -> int:
    best = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and (best is None or len(p) > best[1]):
                best = (i, len(p))
    assert best is not None, f"{module} is in no layer: add it to LAYERS and docs/architecture.md"
    return best[0]


def layer_violations(graph: dict[str, set[str]]) -> list[str]:
    out = []
    output = [n for n, _ in LAYERS].index("output")
    allowed = {[n for n, _ in LAYERS].index(x) for x in OUTPUT_MAY_IMPORT} | {output}
    for m, deps in sorted(graph.items()):
        for d in sorted(deps):
            lm, ld = layer_of(m), layer_of(d)
            if ld > lm or (lm == output and ld not in allowed):
                out.append(f"{m} ({LAYERS[lm][0]}) imports {d} ({LAYERS[ld][0]})")
    return out


def test_the_layer_checker_finds_an_upward_import():
    assert layer_violations({"mjquad.scenario.schema": {"mjquad.control.params"}}) == [
        "mjquad.scenario.schema (scenario) imports mjquad.control.params (control)"]
    assert layer_violations({"mjquad.video.render": {"mjquad.flight.metrics"}}) != []
    assert layer_violations({"mjquad.figures.flight": {"mjquad.control.base"}}) != []  # below, but not the log's
    assert layer_violations({"mjquad.flight.runner": {"mjquad.video", "mjquad.scenario"}}) == []


def test_every_import_follows_the_layers():
    """At every level, function-local imports included: no module reaches up."""
    assert layer_violations(import_graph(all_levels=True)) == []


#: The size above which a module needs its reason in docs/architecture.md [lines]: "about 500"
#: there, so a module of up to 500 lines needs none.
MODULE_SIZE_LINES = 500


def test_every_large_module_has_its_reason_in_the_architecture():
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = text[text.index("## Module sizes"):]
    section = section[: section.find("\n## ", 1)] if "\n## " in section[1:] else section
    modules = sorted((ROOT / "mjquad").rglob("*.py"))
    assert len(modules) > 50  # the package was found (an empty glob would pass any rule)
    large = [p.relative_to(ROOT / "mjquad").as_posix() for p in modules if len(p.read_text().splitlines()) > MODULE_SIZE_LINES]
    missing = [m for m in large if f"`{m}`" not in section]
    assert not missing, f"modules over {MODULE_SIZE_LINES} lines without their reason in docs/architecture.md#module-sizes: {missing}"
