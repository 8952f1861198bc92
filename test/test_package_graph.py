"""The package rules of docs/architecture.md, read from every package's imports and package.xml:

* the node packages (sim_bridge, ilc_controller, ilc_learner) are peers: none imports or depends
  on another, in its modules or its tests (tests that need two nodes live in test/);
* ilc_core has no rclpy and no generated message package, and depends on no ROS package but
  ilc_msgs (whose .msg text the bag schema reads);
* ilc_formats is plain Python (numpy, PyYAML) under everything; ilc_ros never needs the core;
* what a package imports from the workspace, its package.xml declares;
* the simulator needs no scipy, matplotlib or rosbags;
* ilc_bringup, on top, is the one package that may use several node packages (it composes the
  simulator and the controller in one process, and starts the three for `ilc run`); nothing
  depends on it;
* the graph drawn in docs/architecture.md is the graph of the package.xml files.
"""

import ast
import pathlib
import re
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SOURCE = ROOT / "src"
NODE_PACKAGES = {"sim_bridge", "ilc_controller", "ilc_learner"}
LIBRARIES = {"ilc_formats", "ilc_core", "ilc_ros"}
BRINGUP = "ilc_bringup"
PYTHON_PACKAGES = NODE_PACKAGES | LIBRARIES | {BRINGUP}
ROS_RUNTIME = {"rclpy", "rcl_interfaces", "rosidl_runtime_py", "rosidl_parser"}
STANDARD_LIBRARY = set(sys.stdlib_module_names)


def manifest(package):
    root = ElementTree.parse(SOURCE / package / "package.xml").getroot()
    return {element.tag: [] for element in root} | {
        tag: [element.text.strip() for element in root.iter(tag)]
        for tag in ("depend", "exec_depend", "build_depend", "test_depend", "buildtool_depend")}


def runtime_depends(package):
    m = manifest(package)
    return set(m.get("depend", [])) | set(m.get("exec_depend", []))


def all_depends(package):
    return runtime_depends(package) | set(manifest(package).get("test_depend", []))


def imports(path):
    """Top-level names of the absolute imports in one file, and whether they are message
    packages."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


def python_files(package, tests):
    for path in sorted((SOURCE / package).rglob("*.py")):
        in_tests = "test" in path.relative_to(SOURCE / package).parts[:1]
        if path.name != "setup.py" and in_tests == tests:
            yield path


def top_levels(package, tests):
    return {(path, name.split(".")[0], name) for path in python_files(package, tests)
            for name in imports(path)}


def is_message_package(module):
    parts = module.split(".")
    return len(parts) > 1 and parts[1] in ("msg", "srv", "action")


@pytest.mark.parametrize("package", sorted(NODE_PACKAGES))
def test_node_packages_never_import_or_depend_on_a_peer(package):
    peers = NODE_PACKAGES - {package}
    crossing = [f"{path.relative_to(ROOT)} imports {module}" for tests in (False, True)
                for path, top, module in top_levels(package, tests) if top in peers]
    assert not crossing, crossing
    assert not all_depends(package) & peers, (f"{package}/package.xml depends on "
                                              f"{all_depends(package) & peers}")


def test_the_core_has_no_rclpy_and_no_generated_messages():
    offending = [f"{path.relative_to(ROOT)} imports {module}" for tests in (False, True)
                 for path, top, module in top_levels("ilc_core", tests)
                 if top in ROS_RUNTIME | NODE_PACKAGES | {"ilc_ros"} or is_message_package(module)]
    assert not offending, offending
    assert runtime_depends("ilc_core") & (ROS_RUNTIME | NODE_PACKAGES
                                          | {"ilc_ros", BRINGUP}) == set()


def test_ilc_formats_is_plain_python_below_everything():
    outside = [f"{path.relative_to(ROOT)} imports {module}" for tests in (False, True)
               for path, top, module in top_levels("ilc_formats", tests)
               if top not in STANDARD_LIBRARY | {"numpy", "yaml", "ilc_formats", "pytest"}]
    assert not outside, outside
    assert not runtime_depends("ilc_formats") & (PYTHON_PACKAGES | {"ilc_msgs", "rclpy"})


def test_the_shared_ros_layer_never_needs_the_core():
    offending = [f"{path.relative_to(ROOT)} imports {module}" for tests in (False, True)
                 for path, top, module in top_levels("ilc_ros", tests)
                 if top in NODE_PACKAGES | {"ilc_core"}]
    assert not offending, offending
    assert not runtime_depends("ilc_ros") & (NODE_PACKAGES | {"ilc_core"})


@pytest.mark.parametrize("package", sorted(PYTHON_PACKAGES))
def test_every_workspace_import_is_declared_in_package_xml(package):
    workspace = PYTHON_PACKAGES | {"ilc_msgs"}
    for tests, declared in ((False, runtime_depends(package)), (True, all_depends(package))):
        used = {top for _, top, _ in top_levels(package, tests) if top in workspace} - {package}
        assert used <= declared, (f"{package} {'tests ' if tests else ''}import "
                                  f"{sorted(used - declared)} without declaring them in "
                                  "package.xml")


@pytest.mark.parametrize("package", sorted(PYTHON_PACKAGES - {BRINGUP}))
def test_nothing_depends_on_the_bringup_package(package):
    assert BRINGUP not in all_depends(package)
    assert not [path for tests in (False, True) for path, top, _ in top_levels(package, tests)
                if top == BRINGUP]


def runtime_closure(package):
    seen, todo = set(), [package]
    while todo:
        current = todo.pop()
        for dependency in (runtime_depends(current)
                           if (SOURCE / current / "package.xml").exists() else ()):
            if dependency not in seen:
                seen.add(dependency)
                todo.append(dependency)
    return seen


def test_the_simulator_needs_no_scipy_matplotlib_or_rosbags():
    closure = runtime_closure("sim_bridge")
    assert not closure & {"python3-scipy", "python3-matplotlib", "ilc_core"}, closure
    code = ("import sys; import sim_bridge.simulator_node, sim_bridge.physics\n"
            "print(sorted(m for m in ('scipy', 'matplotlib', 'rosbags', 'ilc_core') "
            "if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_importing_the_whole_core_loads_no_ros():
    code = ("import sys, pkgutil, importlib, ilc_core\n"
            "for info in pkgutil.walk_packages(ilc_core.__path__, 'ilc_core.'):\n"
            "    importlib.import_module(info.name)\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'ilc_ros', 'ilc_msgs', 'rcl_interfaces')"
            " or is_msg(m)))\n")
    prelude = ("def is_msg(m):\n    p = m.split('.')\n"
               "    return len(p) > 1 and p[1] in ('msg', 'srv')\n")
    result = subprocess.run([sys.executable, "-c", prelude + code], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def drawn_edges():
    """The edges of the mermaid graph in docs/architecture.md: 'a --> b' means a depends on b."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"```mermaid\n(.*?)```", text, re.S).group(1)
    return {(a, b) for a, b in re.findall(r"^\s*(\w+)\s*-->\s*(\w+)", block, re.M)}


def test_the_architecture_picture_is_the_real_package_graph():
    workspace = PYTHON_PACKAGES | {"ilc_msgs"}
    real = {(package, dependency) for package in PYTHON_PACKAGES
            for dependency in runtime_depends(package) if dependency in workspace}
    assert drawn_edges() == real
