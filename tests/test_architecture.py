"""The layer rule of docs/architecture.md, read from every module's imports (no ROS needed).

Every ``.py`` under ``src/hop_sim/hop_sim`` and ``src/hop_control/hop_control`` is parsed with
``ast``; imports count wherever they stand (module level, functions, ``if TYPE_CHECKING``),
relative or absolute, and so do ``importlib.import_module("...")`` calls with a literal name.
The rules:

- a ``hop_sim`` module imports only modules of a lower rank and of its own layer (``LAYERS``;
  a top-level module or subpackage missing from the table fails until it is given a rank);
- no import cycle between modules of ``hop_sim`` and ``hop_control``;
- ``rclpy``, ``hop_msgs`` and the ROS interface packages are imported only in ``hop_sim.ros``
  and ``hop_control``;
- ``hop_sim`` never imports ``hop_control``;
- no module over ``MAX_MODULE_LINES`` lines, no function over ``MAX_FUNCTION_LINES`` lines
  but the compiled kernels of ``LONG_KERNELS``.
"""

from __future__ import annotations

import ast
import functools
import pathlib
import re
from dataclasses import dataclass, field

import pytest

#: unit (``hop_sim`` or ``hop_sim.<top-level module or subpackage>``) -> (rank, layer).
#: The same table is in docs/architecture.md (``test_layer_table_is_the_one_in_the_docs``).
LAYERS = {
    "hop_sim": (0, "base"),
    "hop_sim.config": (0, "base"),
    "hop_sim.errors": (0, "base"),
    "hop_sim.share": (0, "base"),
    "hop_sim.files": (0, "base"),
    "hop_sim.model": (1, "model"),
    "hop_sim.sim": (2, "sim"),
    "hop_sim.scenario": (3, "scenario"),
    "hop_sim.control": (4, "control"),
    "hop_sim.report": (5, "report"),
    "hop_sim.study": (6, "study"),
    "hop_sim.bag": (6, "bag"),
    "hop_sim.ros": (7, "ros"),
    "hop_sim.cli": (8, "cli"),
}

#: Packages whose import makes a module a ROS module.
ROS_PACKAGES = frozenset({
    "rclpy", "rcl_interfaces", "hop_msgs", "std_msgs", "geometry_msgs", "nav_msgs",
    "visualization_msgs", "rosgraph_msgs", "builtin_interfaces", "action_msgs", "tf2_msgs",
    "simulation_interfaces",
})
ROS_PREFIXES = ("rosidl_",)
#: Where ROS imports belong: the ROS shell of hop_sim and the controller package.
ROS_SHELLS = ("hop_sim.ros", "hop_control")

MAX_MODULE_LINES = 700
MAX_FUNCTION_LINES = 80
#: Compiled kernels that stay longer than MAX_FUNCTION_LINES: qualified name -> why.
#: Each entry must name an existing numba-compiled function that is still over the limit and
#: says why in a comment line right above its decorator.
LONG_KERNELS = {
    "hop_sim.model.overlap._cut":
        "split, its steps would hand a dozen scratch arrays from call to call",
    "hop_sim.model.overlap._columns":
        "split, its steps would allocate and return the face polygons and boxes",
    "hop_sim.model.overlap._ground":
        "the fast path runs at every step on the ground; split, it would allocate per face",
    "hop_sim.model.separation.separations":
        "split, its per-rock loops would pass the shared extents from call to call",
}

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE_DIRS = (ROOT / "src" / "hop_sim" / "hop_sim", ROOT / "src" / "hop_control" / "hop_control")
INTERNAL = ("hop_sim", "hop_control")


@dataclass(frozen=True)
class Module:
    """One source file: its dotted name, the path shown in messages, its text."""

    name: str
    label: str
    source: str = field(repr=False)
    is_package: bool = False

    @property
    def package(self) -> str:
        return self.name if self.is_package else self.name.rpartition(".")[0]


@dataclass(frozen=True)
class Import:
    """``importer`` imports ``target`` (a dotted name, absolute) at ``line``."""

    importer: Module
    target: str
    line: int

    @property
    def where(self) -> str:
        return f"{self.importer.label}:{self.line}"


# --- reading the tree -------------------------------------------------------------------


def tree_modules() -> list[Module]:
    """Every module of the two packages, named as Python imports them."""
    modules = []
    for package_dir in PACKAGE_DIRS:
        for path in sorted(package_dir.rglob("*.py")):
            parts = path.relative_to(package_dir.parent).with_suffix("").parts
            is_package = parts[-1] == "__init__"
            name = ".".join(parts[:-1] if is_package else parts)
            modules.append(Module(name, str(path.relative_to(ROOT)), path.read_text(), is_package))
    return modules


def synthetic_modules(sources: dict[str, str]) -> list[Module]:
    """Modules from strings; a name ending in ``.__init__`` is a package."""
    modules = []
    for name, source in sources.items():
        is_package = name.endswith(".__init__")
        dotted = name.removesuffix(".__init__")
        modules.append(Module(dotted, f"<{name}>", source, is_package))
    return modules


def _package_of(name: str) -> str:
    return name.split(".")[0]


def _internal(name: str) -> bool:
    return _package_of(name) in INTERNAL


@functools.lru_cache(maxsize=None)
def _parsed(module: Module) -> ast.Module:
    return ast.parse(module.source, module.label)


def _absolute(module: Module, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    parts = module.package.split(".")
    base = parts[: len(parts) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _literal_import_module(node: ast.Call) -> str | None:
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
    if name not in ("import_module", "__import__") or not node.args:
        return None
    arg = node.args[0]
    return arg.value if isinstance(arg, ast.Constant) and isinstance(arg.value, str) else None


def imports_of(module: Module, known: set[str]) -> list[Import]:
    """Every import in ``module``, once per line and target; ``from a import b`` targets
    ``a.b`` when that is a module, else ``a``."""
    found = []
    for node in ast.walk(_parsed(module)):
        if isinstance(node, ast.Import):
            found += [Import(module, alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(module, node)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append(Import(module, sub if sub in known else base, node.lineno))
        elif isinstance(node, ast.Call) and (name := _literal_import_module(node)):
            found.append(Import(module, name, node.lineno))
    return list(dict.fromkeys(found))


def resolve(target: str, known: set[str]) -> str | None:
    """The module of ours that importing ``target`` runs: its longest known prefix."""
    parts = target.split(".")
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in known:
            return ".".join(parts[:n])
    return None


def unit_of(name: str) -> str:
    return ".".join(name.split(".")[:2])


# --- the rules ----------------------------------------------------------------------------


def _all_imports(modules: list[Module]) -> list[Import]:
    known = {m.name for m in modules}
    return [imp for m in modules for imp in imports_of(m, known)]


def unresolved_violations(modules: list[Module]) -> list[str]:
    known = {m.name for m in modules}
    return [f"{imp.where}: imports {imp.target}, which is no module of hop_sim or hop_control"
            for imp in _all_imports(modules) if _internal(imp.target) and imp.target not in known]


def layer_violations(modules: list[Module]) -> list[str]:
    """Imports against LAYERS, and hop_sim modules whose unit has no rank."""
    known = {m.name for m in modules}
    found = []
    unranked = sorted({unit_of(m.name) for m in modules
                       if _package_of(m.name) == "hop_sim" and unit_of(m.name) not in LAYERS})
    for unit in unranked:
        label = next(m.label for m in modules if unit_of(m.name) == unit)
        found.append(f"{label}:1: {unit} has no rank in LAYERS (tests/test_architecture.py "
                     "and docs/architecture.md): give it one")
    for imp in _all_imports(modules):
        source, target = imp.importer.name, resolve(imp.target, known)
        if target is None or _package_of(source) != "hop_sim" or _package_of(target) != "hop_sim":
            continue
        su, tu = unit_of(source), unit_of(target)
        if su == tu or su not in LAYERS or tu not in LAYERS:
            continue
        (sr, sl), (tr, tl) = LAYERS[su], LAYERS[tu]
        if sl == tl or tr < sr:
            continue
        rule = ("same rank, different layers: neither may import the other" if tr == sr
                else "a layer imports only lower layers")
        found.append(f"{imp.where}: {source} ({sl}, rank {sr}) imports {target} "
                     f"({tl}, rank {tr}): {rule}")
    return found


def _is_ros(target: str) -> bool:
    top = _package_of(target)
    return top in ROS_PACKAGES or top.startswith(ROS_PREFIXES)


def _in_shell(name: str) -> bool:
    return any(name == s or name.startswith(s + ".") for s in ROS_SHELLS)


def ros_violations(modules: list[Module]) -> list[str]:
    return [f"{imp.where}: {imp.importer.name} imports {imp.target}: only hop_sim.ros and "
            "hop_control import ROS packages"
            for imp in _all_imports(modules)
            if _is_ros(imp.target) and not _in_shell(imp.importer.name)]


def hop_control_violations(modules: list[Module]) -> list[str]:
    return [f"{imp.where}: {imp.importer.name} imports {imp.target}: hop_sim never imports "
            "hop_control"
            for imp in _all_imports(modules)
            if _package_of(imp.importer.name) == "hop_sim"
            and _package_of(imp.target) == "hop_control"]


def _strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative; components in discovery order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        component.append(top)
                        if top == node:
                            break
                    components.append(sorted(component))
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(graph[child]))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return components


def cycle_violations(modules: list[Module]) -> list[str]:
    """Each set of modules that import each other, round, with the imports that close it."""
    known = {m.name for m in modules}
    graph: dict[str, set[str]] = {name: set() for name in known}
    where: dict[tuple[str, str], str] = {}
    for imp in _all_imports(modules):
        target = resolve(imp.target, known)
        if target is not None and target != imp.importer.name:
            graph[imp.importer.name].add(target)
            where.setdefault((imp.importer.name, target), imp.where)
    found = []
    for component in _strongly_connected(graph):
        if len(component) < 2:
            continue
        members = set(component)
        edges = "; ".join(f"{where[a, b]}: {a} -> {b}" for a in component
                          for b in sorted(graph[a] & members))
        found.append(f"import cycle between {', '.join(component)}: {edges}")
    return found


def check(modules: list[Module]) -> list[str]:
    """Every import-rule violation in ``modules``."""
    return (unresolved_violations(modules) + layer_violations(modules) + cycle_violations(modules)
            + ros_violations(modules) + hop_control_violations(modules))


def _functions(module: Module):
    """(qualified name, node) of every function, methods and nested functions included."""
    def walk(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f"{prefix}.{child.name}"
                if not isinstance(child, ast.ClassDef):
                    yield name, child
                yield from walk(child, name)
            else:
                yield from walk(child, prefix)
    yield from walk(_parsed(module), module.name)


def _is_compiled(node: ast.FunctionDef) -> bool:
    return any("jit" in ast.unparse(d) for d in node.decorator_list)


def _commented(module: Module, node: ast.FunctionDef) -> bool:
    first = min([node.lineno] + [d.lineno for d in node.decorator_list])
    lines = module.source.splitlines()
    return first >= 2 and lines[first - 2].lstrip().startswith("#")


def size_violations(modules: list[Module], long_kernels: dict[str, str]) -> list[str]:
    """Modules and functions over the limits, and allow-list entries that no longer hold."""
    found = []
    seen = set()
    for module in modules:
        lines = len(module.source.splitlines())
        if lines > MAX_MODULE_LINES:
            found.append(f"{module.label}:1: {module.name} has {lines} lines "
                         f"(at most {MAX_MODULE_LINES})")
        for name, node in _functions(module):
            length = node.end_lineno - node.lineno + 1
            if name in long_kernels:
                seen.add(name)
                if length <= MAX_FUNCTION_LINES:
                    found.append(f"{module.label}:{node.lineno}: {name} has {length} lines now: "
                                 "drop it from LONG_KERNELS")
                elif not _is_compiled(node):
                    found.append(f"{module.label}:{node.lineno}: {name} is no compiled kernel: "
                                 "LONG_KERNELS is for numba kernels only")
                elif not _commented(module, node):
                    found.append(f"{module.label}:{node.lineno}: {name} is long: say why in a "
                                 "comment line right above it")
            elif length > MAX_FUNCTION_LINES:
                found.append(f"{module.label}:{node.lineno}: {name} has {length} lines "
                             f"(at most {MAX_FUNCTION_LINES})")
    found += [f"LONG_KERNELS names {name}, which no longer exists" for name in
              sorted(set(long_kernels) - seen)]
    return found


# --- the tree obeys the rules -------------------------------------------------------------


@pytest.fixture(scope="module")
def modules() -> list[Module]:
    return tree_modules()


def _report(violations: list[str]) -> str:
    return f"{len(violations)} violation(s):\n" + "\n".join(violations)


def test_the_whole_tree_is_read(modules):
    assert len(modules) > 30, [m.label for m in modules]


def test_every_internal_import_names_a_module(modules):
    violations = unresolved_violations(modules)
    assert not violations, _report(violations)


def test_layers_import_only_downward(modules):
    violations = layer_violations(modules)
    assert not violations, _report(violations)


def test_no_import_cycles(modules):
    violations = cycle_violations(modules)
    assert not violations, _report(violations)


def test_only_the_ros_shell_imports_ros(modules):
    violations = ros_violations(modules)
    assert not violations, _report(violations)


def test_hop_sim_never_imports_hop_control(modules):
    violations = hop_control_violations(modules)
    assert not violations, _report(violations)


def test_modules_and_functions_stay_short(modules):
    violations = size_violations(modules, LONG_KERNELS)
    assert not violations, _report(violations)


def test_layer_table_is_the_one_in_the_docs():
    """Each row of docs/architecture.md's layer table: rank | layer | `units` | ..."""
    documented = {}
    for line in (ROOT / "docs" / "architecture.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[0].isdigit():
            for unit in re.findall(r"`(hop_sim(?:\.\w+)?)`", cells[2]):
                documented[unit] = (int(cells[0]), cells[1].strip("`*"))
    assert documented == LAYERS


# --- the checker finds what it should -----------------------------------------------------

CLEAN = {
    "hop_sim.__init__": "__version__ = '0'\n",
    "hop_sim.errors": "class ConfigError(ValueError):\n    pass\n",
    "hop_sim.config": "from hop_sim.errors import ConfigError\nimport hop_sim\n",
    "hop_sim.model.__init__": "",
    "hop_sim.model.gravity": "import numpy as np\n",
    "hop_sim.model.terrain": "from . import gravity\nfrom hop_sim.config import DEFAULTS\n",
    "hop_sim.sim.__init__": "",
    "hop_sim.sim.hop": "from hop_sim.model import terrain\n",
    "hop_sim.study.__init__": "",
    "hop_sim.study.runner": "from hop_sim.sim.hop import run\nfrom .store import ResultStore\n",
    "hop_sim.study.store": "import sqlite3\n",
    "hop_sim.ros.__init__": "",
    "hop_sim.ros.convert": "from hop_msgs.msg import RoverState\nfrom hop_sim.sim import hop\n",
    "hop_sim.cli": "def main():\n    from hop_sim.ros import convert\n    import hop_sim.study.runner\n",
    "hop_control.__init__": "",
    "hop_control.controller_node": "import rclpy\nfrom hop_sim.ros.convert import x\n",
}


def _with(changes: dict[str, str]) -> list[Module]:
    return synthetic_modules(CLEAN | changes)


def test_checker_passes_a_clean_tree():
    modules = synthetic_modules(CLEAN)
    assert check(modules) == []
    assert size_violations(modules, {}) == []


def test_checker_reports_an_upward_import_with_file_and_line():
    source = "import numpy\nfrom hop_sim.sim.hop import run\n"
    found = layer_violations(_with({"hop_sim.model.gravity": source}))
    assert found == ["<hop_sim.model.gravity>:2: hop_sim.model.gravity (model, rank 1) imports "
                     "hop_sim.sim.hop (sim, rank 2): a layer imports only lower layers"]


def test_checker_reports_an_upward_import_inside_a_function():
    source = "def f():\n    from hop_sim import cli\n"
    found = layer_violations(_with({"hop_sim.study.store": source}))
    assert found == ["<hop_sim.study.store>:2: hop_sim.study.store (study, rank 6) imports "
                     "hop_sim.cli (cli, rank 8): a layer imports only lower layers"]


def test_checker_reports_an_upward_relative_import():
    found = layer_violations(_with({"hop_sim.model.gravity": "from ..sim import hop\n"}))
    assert [f.split(": ")[0] for f in found] == ["<hop_sim.model.gravity>:1"]
    assert "imports hop_sim.sim.hop (sim, rank 2)" in found[0]


def test_checker_reports_an_upward_literal_import_module():
    source = "import importlib\nm = importlib.import_module('hop_sim.ros.convert')\n"
    found = layer_violations(_with({"hop_sim.sim.hop": source}))
    assert [f.split(": ")[0] for f in found] == ["<hop_sim.sim.hop>:2"]
    assert "imports hop_sim.ros.convert (ros, rank 7)" in found[0]


def test_checker_reports_imports_between_same_rank_layers():
    modules = _with({"hop_sim.bag.__init__": "",
                     "hop_sim.bag.mcap_io": "from hop_sim.study import store\n"})
    found = layer_violations(modules)
    assert found == ["<hop_sim.bag.mcap_io>:1: hop_sim.bag.mcap_io (bag, rank 6) imports "
                     "hop_sim.study.store (study, rank 6): same rank, different layers: neither "
                     "may import the other"]


def test_checker_reports_an_unranked_top_level_module():
    found = layer_violations(_with({"hop_sim.gadgets": "import numpy\n"}))
    assert found == ["<hop_sim.gadgets>:1: hop_sim.gadgets has no rank in LAYERS "
                     "(tests/test_architecture.py and docs/architecture.md): give it one"]


def test_checker_reports_an_import_of_a_missing_module():
    source = "from hop_sim.model.rocks import field\n"
    found = unresolved_violations(_with({"hop_sim.sim.hop": source}))
    assert found == ["<hop_sim.sim.hop>:1: imports hop_sim.model.rocks, which is no module of "
                     "hop_sim or hop_control"]


def test_checker_reports_a_cycle_with_the_imports_that_close_it():
    source = "from hop_sim.model.terrain import Terrain\n"
    found = cycle_violations(_with({"hop_sim.model.gravity": source}))
    assert found == ["import cycle between hop_sim.model.gravity, hop_sim.model.terrain: "
                     "<hop_sim.model.gravity>:1: hop_sim.model.gravity -> hop_sim.model.terrain; "
                     "<hop_sim.model.terrain>:1: hop_sim.model.terrain -> hop_sim.model.gravity"]


def test_checker_reports_a_cycle_through_both_packages():
    source = "def f():\n    import hop_control.controller_node\n"
    found = cycle_violations(_with({"hop_sim.model.gravity": source}))
    assert len(found) == 1
    assert found[0].startswith("import cycle between hop_control.controller_node, "
                               "hop_sim.model.gravity, hop_sim.model.terrain, hop_sim.ros.convert, "
                               "hop_sim.sim.hop: ")


def test_checker_reports_rclpy_in_the_model():
    source = "def f():\n    import rclpy.node\n"
    found = ros_violations(_with({"hop_sim.model.gravity": source}))
    assert found == ["<hop_sim.model.gravity>:2: hop_sim.model.gravity imports rclpy.node: only "
                     "hop_sim.ros and hop_control import ROS packages"]


def test_checker_reports_ros_messages_outside_the_shell():
    source = "from geometry_msgs.msg import Point\nimport rosidl_runtime_py\n"
    found = ros_violations(_with({"hop_sim.study.store": source}))
    assert [f.split(": ")[0] for f in found] == ["<hop_sim.study.store>:1", "<hop_sim.study.store>:2"]


def test_checker_reports_hop_sim_importing_hop_control():
    source = "from hop_control import controller_node\n"
    found = hop_control_violations(_with({"hop_sim.cli": source}))
    assert found == ["<hop_sim.cli>:1: hop_sim.cli imports hop_control.controller_node: hop_sim "
                     "never imports hop_control"]


def _long_body() -> str:
    return "".join(f"    x{i} = {i}\n" for i in range(MAX_FUNCTION_LINES))


def test_checker_reports_long_functions_and_modules():
    source = f"def run():\n{_long_body()}" + "\n" * MAX_MODULE_LINES
    found = size_violations(_with({"hop_sim.sim.hop": source}), {})
    assert found == [f"<hop_sim.sim.hop>:1: hop_sim.sim.hop has {MAX_MODULE_LINES + 81} lines "
                     f"(at most {MAX_MODULE_LINES})",
                     f"<hop_sim.sim.hop>:1: hop_sim.sim.hop.run has 81 lines "
                     f"(at most {MAX_FUNCTION_LINES})"]


def test_checker_holds_the_kernel_allow_list_to_account():
    body = _long_body()
    source = (f"# Long: why.\n@_jit\ndef kernel():\n{body}"
              f"@_jit\ndef silent():\n{body}"
              f"# Long: why.\ndef plain():\n{body}"
              "@_jit\ndef short():\n    pass\n")
    allowed = {f"hop_sim.model.gravity.{n}": "why"
               for n in ("kernel", "silent", "plain", "short", "gone")}
    found = size_violations(_with({"hop_sim.model.gravity": source}), allowed)
    assert found == [
        "<hop_sim.model.gravity>:85: hop_sim.model.gravity.silent is long: say why in a comment "
        "line right above it",
        "<hop_sim.model.gravity>:167: hop_sim.model.gravity.plain is no compiled kernel: "
        "LONG_KERNELS is for numba kernels only",
        "<hop_sim.model.gravity>:249: hop_sim.model.gravity.short has 2 lines now: "
        "drop it from LONG_KERNELS",
        "LONG_KERNELS names hop_sim.model.gravity.gone, which no longer exists",
    ]
