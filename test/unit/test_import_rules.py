"""The package's import rules, read statically from the sources (ast; nothing is imported).

1. No import cycle among the package's modules — neither through module-level imports nor
   closed by a function-local import (a local import used to break a cycle is still one).
2. Only harness_learning.ros imports rospy or ROS packages (messages included); the method
   (everything outside ros/ and sim/) imports neither harness_learning.sim nor .ros;
   sim/offline/ (the loop on the simulator without ROS) may import sim/, not ros/; the rest of
   sim/ imports neither ros/ nor sim/offline/.
3. The C++ core (src/core/) includes no ROS header.
4. Every public class and function name is defined in one module only (so an import names
   one thing); the allow-list is short and says why.
5. The method is grouped by domain in subpackages with an order (METHOD_ORDER, bottom first):
   a subpackage imports only itself and those below it (the C++ core from anywhere), and no
   method module lies outside them.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "src" / "harness_learning"
CORE = ROOT / "src" / "core"

#: Top-level names that are ROS: client libraries, tools, and message packages (also any
#: ``*_msgs`` / ``*_srvs``); harness_learning.msg/.srv are the package's generated messages.
ROS_MODULES = {"rospy", "roslib", "rosgraph", "rostest", "rosbag", "actionlib", "tf", "tf2_ros",
               "tf2_py", "tf2_geometry_msgs", "cv_bridge", "message_filters", "genpy",
               "dynamic_reconfigure", "franka_gripper"}
GENERATED = ("harness_learning.msg", "harness_learning.srv")
ROS_INCLUDE = re.compile(
    r'^\s*#\s*include\s*[<"](ros/|rosbag/|tf2?_ros/|actionlib/|cv_bridge/|image_transport/|'
    r'[a-z0-9_]+_msgs/|[a-z0-9_]+_srvs/)[^\n]*', re.M)


@dataclass(frozen=True)
class Import:
    source: str  # importing module, e.g. harness_learning.tasks.path
    module: str  # imported module, absolute (``from module import names``)
    names: tuple[str, ...]  # names taken from it (empty for ``import module``)
    line: int
    local: bool  # inside a function body (executed on call, not on import)


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _enclosed(node: ast.AST, parents: dict[ast.AST, ast.AST], kinds: tuple[type, ...],
              test: str = "") -> bool:
    while node in parents:
        node = parents[node]
        if isinstance(node, kinds) and (not test or test in ast.unparse(node.test)):
            return True
    return False


def imports_of(source: str, text: str, is_package: bool) -> list[Import]:
    """Every import statement of a module's source, relative imports resolved (imports under
    ``if TYPE_CHECKING:`` are left out: they never run)."""
    tree = ast.parse(text)
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    found = []
    for node in ast.walk(tree):
        if (not isinstance(node, ast.Import | ast.ImportFrom)
                or _enclosed(node, parents, (ast.If,), "TYPE_CHECKING")):
            continue
        local = _enclosed(node, parents, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        if isinstance(node, ast.Import):
            found += [Import(source, a.name, (), node.lineno, local) for a in node.names]
            continue
        base = node.module or ""
        if node.level:
            anchor = source.split(".") if is_package else source.split(".")[:-1]
            anchor = anchor[: len(anchor) - (node.level - 1)]
            base = ".".join([*anchor, base] if base else anchor)
        found.append(Import(source, base, tuple(a.name for a in node.names), node.lineno, local))
    return found


def package_imports(package: Path = PACKAGE) -> list[Import]:
    found = []
    for path in sorted(package.rglob("*.py")):
        found += imports_of(module_name(path, package), path.read_text(encoding="utf-8"),
                            path.name == "__init__.py")
    return found


def _ancestors(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[:n]) for n in range(1, len(parts))]


def _graph(imports: list[Import], modules: set[str], with_local: bool) -> dict[str, set[str]]:
    """Edges between the package's modules. ``from X import name`` depends on the module X.name
    when there is one, else on X; importing a.b.c also runs the __init__ of a.b (unless the
    importer is itself inside a.b, whose __init__ is then already running)."""
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for imp in imports:
        if imp.local and not with_local:
            continue
        submodules = [f"{imp.module}.{n}" for n in imp.names if f"{imp.module}.{n}" in modules]
        plain = not imp.names or len(submodules) < len(imp.names)
        own = set(_ancestors(imp.source))
        for target in submodules + ([imp.module] if plain else []):
            deps = [p for p in _ancestors(target) if p not in own] + [target]
            graph[imp.source] |= {d for d in deps if d in modules and d != imp.source}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import cycle [a, b, ..., a] of the graph, or [] when it has none."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt):], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return []

    for start in sorted(graph):
        if start not in state and (cycle := visit(start)):
            return cycle
    return []


def cycles(package: Path = PACKAGE) -> tuple[list[str], list[str]]:
    """(a cycle of module-level imports, a cycle that needs a function-local import)."""
    modules = {module_name(p, package) for p in package.rglob("*.py")}
    imports = package_imports(package)
    return (find_cycle(_graph(imports, modules, with_local=False)),
            find_cycle(_graph(imports, modules, with_local=True)))


def is_ros(target: str) -> bool:
    top = target.split(".")[0]
    return (top in ROS_MODULES or top.endswith(("_msgs", "_srvs"))
            or any(target == g or target.startswith(g + ".") for g in GENERATED))


OFFLINE = "harness_learning.sim.offline"


def _layer(module: str) -> str:
    if module == OFFLINE or module.startswith(OFFLINE + "."):
        return "offline"
    parts = module.split(".")
    return parts[1] if len(parts) >= 2 and parts[1] in ("ros", "sim") else "method"


#: The method's subpackages, bottom first: each may import only itself and those before it.
METHOD_ORDER = ("common", "tasks", "vision", "execution", "robot", "board", "alignment",
                "learning", "harness")
#: Modules of the method directly in the package: its __init__ and the C++ core's binding.
METHOD_TOP = ("harness_learning", "harness_learning.core")


def _domain(module: str) -> str | None:
    """The method subpackage of a module (None: the package itself, the core, ros/, sim/)."""
    parts = module.split(".")
    return parts[1] if len(parts) >= 2 and parts[1] in METHOD_ORDER else None


def order_breaks(package: Path = PACKAGE) -> list[str]:
    """'module:line imports target (reason)' for every import of a method subpackage that
    reaches one above it, and 'module (reason)' for a method module outside the subpackages."""
    breaks = []
    for path in sorted(package.rglob("*.py")):
        module = module_name(path, package)
        if (_layer(module) == "method" and _domain(module) is None
                and module not in METHOD_TOP):
            breaks.append(f"{module} (a method module outside the domain subpackages)")
    for imp in package_imports(package):
        own = _domain(imp.source)
        if own is None:
            continue
        for target in [imp.module] + [f"{imp.module}.{n}" for n in imp.names]:
            other = _domain(target)
            if other is not None and METHOD_ORDER.index(other) > METHOD_ORDER.index(own):
                breaks.append(f"{imp.source}:{imp.line} imports {target} ({own} is below "
                              f"{other})")
                break
    return breaks


def _within(*packages: str):
    return lambda t: any(t == p or t.startswith(p + ".") for p in packages)


def rule_breaks(package: Path = PACKAGE) -> list[str]:
    """'module:line imports target (rule)' for every import that breaks a layer rule."""
    breaks = []
    for imp in package_imports(package):
        layer = _layer(imp.source)
        targets = [imp.module] + [f"{imp.module}.{n}" for n in imp.names]
        rules = [(layer != "ros", is_ros, "ROS outside harness_learning.ros"),
                 (layer == "method", _within("harness_learning.sim", "harness_learning.ros"),
                  "the method imports the simulator or the ROS layer"),
                 (layer == "sim", _within("harness_learning.ros", OFFLINE),
                  "the simulator imports the ROS layer"),
                 (layer == "offline", _within("harness_learning.ros"),
                  "the offline adapter imports the ROS layer")]
        for applies, forbidden, rule in rules:
            hit = next((t for t in targets if forbidden(t)), None) if applies else None
            if hit is not None:
                breaks.append(f"{imp.source}:{imp.line} imports {hit} ({rule})")
    return breaks


def ros_includes(core: Path = CORE) -> list[str]:
    """'file:line: #include ...' of every ROS header the C++ core includes."""
    found = []
    for path in sorted(p for p in core.rglob("*") if p.suffix in {".cpp", ".hpp", ".h", ".cc"}):
        text = path.read_text(encoding="utf-8")
        for match in ROS_INCLUDE.finditer(text):
            line = text.count("\n", 0, match.start()) + 1
            found.append(f"{path.relative_to(core.parent)}:{line}: {match.group(0).strip()}")
    return found


#: Names that may be defined in several modules, and why.
SHARED_NAMES = {
    "main": "the entry point of each node or command-line module (nodes/* call module.main)",
}


def public_definitions(package: Path = PACKAGE) -> dict[str, list[str]]:
    """Public (no leading underscore) module-level class and function names -> modules."""
    found: dict[str, list[str]] = {}
    for path in sorted(package.rglob("*.py")):
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if (isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
                    and not node.name.startswith("_")):
                found.setdefault(node.name, []).append(module_name(path, package))
    return found


def duplicate_names(package: Path = PACKAGE) -> dict[str, list[str]]:
    return {name: modules for name, modules in public_definitions(package).items()
            if len(modules) > 1 and name not in SHARED_NAMES}


def test_the_package_has_no_import_cycle() -> None:
    module_level, with_local = cycles()
    assert module_level == [], " -> ".join(module_level)
    assert with_local == [], "a function-local import closes the cycle " + " -> ".join(with_local)


def test_no_module_outside_ros_imports_rospy() -> None:
    assert rule_breaks() == []


def test_each_method_subpackage_imports_only_those_below_it() -> None:
    assert order_breaks() == []


def test_every_method_subpackage_says_what_it_owns_and_may_import() -> None:
    for domain in METHOD_ORDER:
        init = PACKAGE / domain / "__init__.py"
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
        assert "Owns" in doc and ("May import" in doc or "Imports nothing" in doc), init


def test_the_cpp_core_includes_no_ros_header() -> None:
    assert ros_includes() == []


def test_public_names_are_unique_across_the_package() -> None:
    assert duplicate_names() == {}


def test_the_rules_see_what_they_must(tmp_path: Path) -> None:
    """The checks on a small package that breaks each rule once (so they can fail)."""
    pkg = tmp_path / "harness_learning"
    for sub, text in {
        "__init__.py": "",
        "a.py": "from . import b\n",
        "b.py": "def f():\n    from harness_learning import a\n",
        "c.py": "import numpy\nfrom harness_learning.sim import world\n",
        "d.py": "def g():\n    from geometry_msgs.msg import Point\n",
        "ros/__init__.py": "", "ros/node.py": "import rospy\nfrom ..msg import Path\n",
        "sim/__init__.py": "",
        "sim/world.py": "from ..d import g\nfrom harness_learning import ros\n",
        "e.py": "from harness_learning.msg import Path\n",
        "f.py": "from harness_learning.sim.offline import run\n",
        "sim/offline/__init__.py": "",
        "sim/offline/run.py": "import rospy\nfrom harness_learning.sim import world\n"
                          "from harness_learning.ros import node\n",
    }.items():
        (pkg / sub).parent.mkdir(parents=True, exist_ok=True)
        (pkg / sub).write_text(text)
    module_level, with_local = cycles(pkg)
    assert module_level == []
    assert with_local == ["harness_learning.a", "harness_learning.b", "harness_learning.a"]
    assert sorted(rule_breaks(pkg)) == [
        "harness_learning.c:2 imports harness_learning.sim (the method imports the simulator "
        "or the ROS layer)",
        "harness_learning.d:2 imports geometry_msgs.msg (ROS outside harness_learning.ros)",
        "harness_learning.e:1 imports harness_learning.msg (ROS outside harness_learning.ros)",
        "harness_learning.f:1 imports harness_learning.sim.offline (the method imports the "
        "simulator or the ROS layer)",
        "harness_learning.sim.offline.run:1 imports rospy (ROS outside harness_learning.ros)",
        "harness_learning.sim.offline.run:3 imports harness_learning.ros (the offline adapter "
        "imports the ROS layer)",
        "harness_learning.sim.world:2 imports harness_learning.ros (the simulator imports the "
        "ROS layer)",
    ]
    order = tmp_path / "ordered" / "harness_learning"
    for sub, text in {
        "__init__.py": "", "loose.py": "",
        "common/__init__.py": "", "common/q.py": "from harness_learning.tasks.path import P\n",
        "tasks/__init__.py": "", "tasks/path.py": "from harness_learning.common import q\n"
                                                   "from harness_learning import core\n",
        "harness/__init__.py": "", "harness/plan.py": "from ..tasks.path import P\n",
    }.items():
        (order / sub).parent.mkdir(parents=True, exist_ok=True)
        (order / sub).write_text(text)
    assert order_breaks(order) == [
        "harness_learning.loose (a method module outside the domain subpackages)",
        "harness_learning.common.q:1 imports harness_learning.tasks.path (common is below "
        "tasks)"]
    (pkg / "sim" / "config.py").write_text("class CameraConfig:\n    pass\n\n"
                                           "def _helper():\n    pass\n\ndef main():\n    pass\n")
    (pkg / "vision.py").write_text("class CameraConfig:\n    pass\n\n"
                                   "def _helper():\n    pass\n\ndef main():\n    pass\n")
    assert duplicate_names(pkg) == {
        "CameraConfig": ["harness_learning.sim.config", "harness_learning.vision"]}
    core = tmp_path / "core"
    core.mkdir()
    (core / "ok.cpp").write_text('#include <Eigen/Dense>\n#include "harness_learning/force.hpp"\n')
    (core / "node.cpp").write_text("#include <Eigen/Dense>\n#include <ros/ros.h>\n"
                                   "#include <geometry_msgs/WrenchStamped.h>\n")
    assert [f.split(": ")[1] for f in ros_includes(core)] == [
        "#include <ros/ros.h>", "#include <geometry_msgs/WrenchStamped.h>"]
