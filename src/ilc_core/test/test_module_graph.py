"""The engine's modules import each other without a cycle, none hidden in a function either."""

import ast
import pathlib
import subprocess
import sys

import ilc_core

PACKAGE_ROOT = pathlib.Path(ilc_core.__file__).resolve().parent


def module_names() -> dict:
    """{dotted module name: path} of every module of ilc_core (a package is its __init__)."""
    names = {}
    for path in sorted(PACKAGE_ROOT.rglob("*.py")):
        parts = ("ilc_core",) + path.relative_to(PACKAGE_ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join(parts)] = path
    return names


def imported_modules(name: str, path: pathlib.Path, modules) -> set:
    """The ilc_core modules ``name`` imports anywhere in its code, at the top or inside a
    function."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module
            # `from package import module` imports the module; `from module import name` the module
            found.update(f"{source}.{alias.name}" if f"{source}.{alias.name}" in modules
                         else source for alias in node.names)
    return {module for module in found if module in modules and module != name}


def import_graph() -> dict:
    modules = module_names()
    return {name: imported_modules(name, path, modules) for name, path in modules.items()}


def cycles(graph) -> list:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph[node]:
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_module_graph_of_ilc_core_has_no_cycle():
    graph = import_graph()
    assert graph["ilc_core.filters"] >= {"ilc_core.filter_base", "ilc_core.fir_filters",
                                         "ilc_core.iir_filters"}
    assert graph["ilc_core.laws.base"] >= {"ilc_core.certificate", "ilc_core.trial"}
    assert cycles(graph) == []


def test_the_cycle_finder_sees_a_cycle_through_a_function_level_import():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_filter_base_imports_and_combines_filters_on_its_own():
    code = ("import sys\n"
            "from ilc_core import filter_base\n"
            "combined = 2.0 * filter_base.Gain(0.5) + 1.0\n"
            "assert 'ilc_core.filters' not in sys.modules, 'filter_base pulled in filters'\n"
            "print(combined.frequency_response([0.0], 0.01)[0].real)\n")
    # run from the package's source root, so that the interpreter imports the ilc_core under test
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, cwd=PACKAGE_ROOT.parent)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "2.0"
