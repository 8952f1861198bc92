"""A node's parameter table (``ilc_formats.parameter_table``) declared on an rclpy node.

Every entry is declared with a descriptor: its description, its type, read-only unless the table
says it may change at run time, ranges for numbers and the allowed values in words. Values are
checked by the table's own rules, so a node refuses exactly what ``ParameterTable.values``
refuses without ROS, with the same message. ``FROM_NODE`` entries are declared by type first;
the node re-declares them with the value in force (``show_values_in_force``), so that
``ros2 param get`` and ``ros2 param dump`` show every value, and a dump fed back with
``--params-file`` starts the same node.

A parameter file given on the command line with no section for any node of the program (a
section applies as rcl decides it: ``/**``, ``/**/<name>``, ``/<namespace>/<name>``) is warned
about once the nodes have declared their tables, naming the file and the sections it has: rcl
ignores such a file silently, and the usual cause is a file keyed for another node name or
namespace. ``node_main`` tells which files were given (rclpy keeps only their merged values)
and logs the warning, also before the FATAL line of a node that cannot start.

Overrides (files, ``-p``, ``parameter_overrides``) are read with rclpy's public API only: a node
declaring a table is created with ``automatically_declare_parameters_from_overrides=True``, so
rclpy declares every override, undescribed, before the node runs. ``declare_table`` notes them,
then re-declares each table entry among them with its descriptor (rclpy applies the override
again); ``unknown_overrides`` names those left and undeclares them, so that ``ros2 param list``
shows only the node's parameters. A node created without that option is refused as soon as one
of its table's entries is seen overridden.

A program may give every node it builds other defaults than the tables' (``node_main``:
``NodeProgram.default_executor``, see :func:`set_program_defaults`); a file or ``-p`` still wins.
"""

from __future__ import annotations

import dataclasses
import weakref
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Set, Tuple

import yaml

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.type_description_service import START_TYPE_DESCRIPTION_SERVICE_PARAM

from ilc_formats.parameter_files import ParameterError, section_applies
from ilc_formats.parameter_table import (FROM_NODE, REQUIRED, ROS_NODE_PARAMETERS, ParameterSpec,
                                         ParameterTable, ParameterType)

_ROS_TYPES = {
    ParameterType.BOOL: Parameter.Type.BOOL, ParameterType.INTEGER: Parameter.Type.INTEGER,
    ParameterType.DOUBLE: Parameter.Type.DOUBLE, ParameterType.STRING: Parameter.Type.STRING,
    ParameterType.BOOL_ARRAY: Parameter.Type.BOOL_ARRAY,
    ParameterType.INTEGER_ARRAY: Parameter.Type.INTEGER_ARRAY,
    ParameterType.DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY,
    ParameterType.STRING_ARRAY: Parameter.Type.STRING_ARRAY,
    ParameterType.NUMBER_OR_LIST: Parameter.Type.DOUBLE_ARRAY,
}
# Numbers YAML may write as integers, and "one number or one per joint": typed by the table's
# checks.
_LOOSE = (ParameterType.DOUBLE, ParameterType.DOUBLE_ARRAY, ParameterType.NUMBER_OR_LIST)

# Called with a changed parameter's checked value; returns None to accept, or the reason to refuse.
ChangeHandler = Callable[[str, Any], Optional[str]]


def _descriptor(spec: ParameterSpec, read_only: bool) -> ParameterDescriptor:
    extra: Dict[str, Any] = {}
    if (spec.type is ParameterType.DOUBLE and spec.minimum is not None
            and spec.maximum is not None):
        extra["floating_point_range"] = [FloatingPointRange(from_value=float(spec.minimum),
                                                            to_value=float(spec.maximum),
                                                            step=0.0)]
    if (spec.type is ParameterType.INTEGER and spec.minimum is not None
            and spec.maximum is not None):
        extra["integer_range"] = [IntegerRange(from_value=int(spec.minimum),
                                               to_value=int(spec.maximum), step=1)]
    return ParameterDescriptor(description=spec.description, read_only=read_only,
                               additional_constraints=spec.constraints(),
                               dynamic_typing=spec.type in _LOOSE, **extra)


def _python_value(value: Any) -> Any:
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, "typecode") else value


def _source(node: Node) -> str:
    return f"node {node.get_fully_qualified_name()}"


@dataclasses.dataclass
class _Overrides:
    """A node's parameters as rclpy declared them at its creation, before any table."""

    given: Dict[str, Any]  # name -> value: the overrides, and rclpy's own (use_sim_time, ...)
    pending: Set[str]      # overrides still declared as rclpy did, undescribed


_OVERRIDES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_PROGRAM_DEFAULTS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
# As rclpy's TypeDescriptionService describes it when no override declared it first.
_TYPE_DESCRIPTION = "If enabled, start the ~/get_type_description service."


def _overrides(node: Node) -> _Overrides:
    """The node's overrides, noted at the first call: before the node declares any parameter."""
    overrides = _OVERRIDES.get(node)
    if overrides is None:
        declared = node.get_parameters_by_prefix("")
        overrides = _Overrides({name: parameter.value for name, parameter in declared.items()},
                               {name for name in declared if name not in ROS_NODE_PARAMETERS})
        _OVERRIDES[node] = overrides
        _keep_type_description_read_only(node)
    return overrides


def _keep_type_description_read_only(node: Node) -> None:
    """rclpy declares start_type_description_service read-only, unless an override declared it
    first: then it is re-declared so, with its value (it is read once, at the node's creation)."""
    name = START_TYPE_DESCRIPTION_SERVICE_PARAM
    if node.has_parameter(name) and not node.describe_parameter(name).read_only:
        value = node.get_parameter(name).value
        node.undeclare_parameter(name)
        node.declare_parameter(name, value, ParameterDescriptor(description=_TYPE_DESCRIPTION,
                                                                read_only=True),
                               ignore_override=True)


def set_program_defaults(context, defaults: Mapping[str, Any]) -> None:
    """Defaults a program gives the table entries of every node on ``context`` in place of the
    tables' own (``{"executor": "events"}``); a file or ``-p`` still wins. Replaces what was set
    before; ``{}`` clears it."""
    _PROGRAM_DEFAULTS[context] = dict(defaults)


def _overridden(value: Any, initial: Any) -> bool:
    """Whether a just declared parameter has a value other than the one it was declared with."""
    if value is None:
        return False
    if initial is None or isinstance(initial, Parameter.Type):
        return True
    return _python_value(value) != _python_value(initial)


def _initial(spec: ParameterSpec, program_defaults: Mapping[str, Any]) -> Any:
    """What ``spec`` is declared with: its default (the program's, if it gives one), else its
    type (uninitialised), or nothing (NOT_SET) for the loosely typed numbers."""
    if spec.has_default:
        return program_defaults.get(spec.name, spec.default)
    return None if spec.type in _LOOSE else _ROS_TYPES[spec.type]


def _declare(node: Node, spec: ParameterSpec, initial: Any, source: str) -> Any:
    """Declare ``spec`` (the override wins over ``initial``); its value, None if it has none."""
    # FROM_NODE entries stay writable until show_values_in_force re-declares them.
    read_only = spec.read_only and spec.default is not FROM_NODE
    try:
        node.declare_parameter(spec.name, initial, _descriptor(spec, read_only))
        return node.get_parameter(spec.name).value
    except ParameterUninitializedException:
        return None
    except (InvalidParameterTypeException, InvalidParameterValueException) as error:
        raise ParameterError(f"{source}: parameter {spec.name!r} ({spec.type.value}: "
                             f"{spec.description}): {error}") from None


def declare_table(node: Node, parameters: ParameterTable, on_change: Optional[ChangeHandler] = None
                  ) -> Dict[str, Any]:
    """Declare every entry on ``node``; return the values in force (flat dotted names), checked.

    FROM_NODE entries appear only when given. A missing REQUIRED entry, a wrong type or a value out
    of range raises ParameterError naming the node, the parameter and the problem. Entries the
    table marks settable (read_only False) are checked again on every change, then passed to
    ``on_change``, which may refuse with a reason.

    ``node`` must be created with ``automatically_declare_parameters_from_overrides=True`` and
    call this before declaring any parameter of its own (RuntimeError when an entry turns out
    overridden although rclpy declared no override for it).
    """
    source = _source(node)
    note_node(node)
    overrides = _overrides(node)
    program_defaults = _PROGRAM_DEFAULTS.get(node.context, {})
    values: Dict[str, Any] = {}
    for spec in parameters:
        if spec.name in overrides.pending:  # declared by rclpy from the override, undescribed
            node.undeclare_parameter(spec.name)
            overrides.pending.discard(spec.name)
        initial = _initial(spec, program_defaults)
        value = _declare(node, spec, initial, source)
        if spec.name not in overrides.given and _overridden(value, initial):
            raise RuntimeError(f"{source} has parameter {spec.name!r} overridden, but rclpy "
                               "did not declare its overrides: create the node with "
                               "automatically_declare_parameters_from_overrides=True")
        if value is None:
            if spec.default is REQUIRED:
                raise ParameterError(f"{source}: parameter {spec.name!r} is required "
                                     f"({spec.description})")
            continue
        values[spec.name] = spec.check(_python_value(value), source)
    settable = {spec.name: spec for spec in parameters if not spec.read_only}
    if settable:
        node.add_on_set_parameters_callback(
            lambda changed: _check_changes(changed, settable, source, on_change))
    return values


def _check_changes(changed, settable: Mapping[str, ParameterSpec], source: str,
                   on_change: Optional[ChangeHandler]) -> SetParametersResult:
    checked = []
    for parameter in changed:
        spec = settable.get(parameter.name)
        if spec is None:
            continue  # not ours to judge (read-only ones are refused by rclpy before this)
        try:
            checked.append((parameter.name, spec.check(_python_value(parameter.value), source)))
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
    for name, value in checked:
        reason = on_change(name, value) if on_change is not None else None
        if reason:
            return SetParametersResult(successful=False, reason=reason)
    return SetParametersResult(successful=True)


def show_values_in_force(node: Node, parameters: ParameterTable, values: Mapping[str, Any],
                         replace_overrides: bool = False) -> None:
    """Re-declare FROM_NODE entries with the values the node derived (read-only as the table says).

    By default a given override (from a file or -p) wins, as at the first declaration: the node
    derived the same value from it. ``replace_overrides`` shows the value in force instead, for
    nodes that resolve what they were given (a relative path made absolute, one number made one
    per joint): what ``ros2 param get`` shows is then exactly what the node uses.
    """
    for name, value in values.items():
        spec = parameters[name]
        if spec.default is not FROM_NODE:
            raise ValueError(f"parameter {name} is not a FROM_NODE entry")
        value = spec.check(_python_value(value), _source(node))
        if node.has_parameter(name):
            node.undeclare_parameter(name)
        node.declare_parameter(name, value, _descriptor(spec, spec.read_only),
                               ignore_override=replace_overrides)


def unknown_overrides(node: Node, parameters: ParameterTable) -> list:
    """Overrides given to ``node`` (files, -p) that name none of its parameters: typos, or keys
    of another node in a shared file section. Called once the node declared its table(s): the
    overrides no table re-declared are undeclared (rclpy declared them at the node's creation),
    so that ``ros2 param list`` shows only the node's parameters."""
    overrides = _overrides(node)
    for name in sorted(overrides.pending):
        node.undeclare_parameter(name)
    overrides.pending.clear()
    return parameters.unknown(overrides.given)


# ------------------------------------------------------- parameter files given on the command line
ROS_ARGUMENTS_WITH_VALUE = frozenset({"-r", "--remap", "-p", "--param", "-e", "--enclave",
                                      "--log-level", "--log-file-name", "--log-config-file"})
_GIVEN: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


@dataclasses.dataclass
class _GivenFiles:
    files: Tuple[str, ...]
    # (fully qualified name, name)
    nodes: List[Tuple[str, str]] = dataclasses.field(default_factory=list)


def parameter_file_arguments(args: Sequence[str]) -> List[str]:
    """The ``--params-file`` paths in a command line, in order (rcl's syntax: inside ``--ros-args``
    sections, each ended by ``--`` or the end of the line)."""
    files: List[str] = []
    inside, index, args = False, 0, list(args)
    while index < len(args):
        token = args[index]
        if token == "--ros-args":
            inside = True
        elif inside and token == "--":
            inside = False
        elif inside and token == "--params-file" and index + 1 < len(args):
            files.append(args[index + 1])
            index += 1
        elif inside and token in ROS_ARGUMENTS_WITH_VALUE:
            index += 1
        index += 1
    return files


def remember_parameter_files(context, args: Sequence[str]) -> None:
    """Note the parameter files ``args`` give to the nodes of ``context`` (rclpy keeps only their
    merged values), so that :func:`warn_about_parameter_files` can say when one sets nothing."""
    _GIVEN[context] = _GivenFiles(tuple(parameter_file_arguments(args)))


def note_node(node: Node) -> None:
    """Count ``node`` among those the remembered files are for (``declare_table`` calls it)."""
    given = _GIVEN.get(node.context)
    entry = (node.get_fully_qualified_name(), node.get_name())
    if given is not None and entry not in given.nodes:  # declare_table runs once per table
        given.nodes.append(entry)


def parameter_files_setting_nothing(context) -> List[Tuple[str, List[str], List[str]]]:
    """(path, its section keys, the nodes) of each remembered parameter file with no section for
    any node noted on ``context``."""
    given = _GIVEN.get(context)
    if given is None or not given.nodes:
        return []
    found = []
    for path in given.files:
        try:
            with open(path, encoding="utf-8") as stream:
                document = yaml.safe_load(stream)
        except (OSError, yaml.YAMLError):
            continue  # rcl has read it already (or it is a program's own, gone): nothing to add
        keys = [str(key) for key in document] if isinstance(document, dict) else []
        if not any(section_applies(key, name) for key in keys for name, _ in given.nodes):
            found.append((path, keys, [name for name, _ in given.nodes]))
    return found


def warn_about_parameter_files(context, logger) -> None:
    """Log a warning for each parameter file that sets nothing for the program's nodes."""
    given = _GIVEN.get(context)
    for path, keys, names in parameter_files_setting_nothing(context):
        forms = ", ".join(f"'/**/{short}' or '{name}'" for name, short in given.nodes)
        logger.warning(f"parameter file {path} sets nothing for {', '.join(names)}: "
                       f"its sections are {keys} (a section applies as '/**', {forms})")
