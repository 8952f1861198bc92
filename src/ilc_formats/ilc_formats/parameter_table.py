"""A node's parameters as one table: name, type, default, description, constraints.

Every node of the workspace declares its parameters from such a table (``ilc_ros.parameters``
does the rclpy part), and the same table checks values without ROS, so a parameter file can be
validated by a test or by ``ilc`` before any node starts. A value is one a ROS 2 parameter can
hold; a table entry says how it may be given:

* a plain default: the value when the parameter is not given;
* ``REQUIRED``: no default; a node started without it stops and names it;
* ``FROM_NODE``: the node derives the value from the others (the robot's control period, its
  joint names): it is declared by type first and re-declared with the value in force once the
  node knows it, so ``ros2 param get`` and ``ros2 param dump`` always show the truth.

``NUMBER_OR_LIST`` is "one number for all joints, or one per joint": a double or a double
array, integers accepted (YAML writes ``100`` for 100.0).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, Dict, Iterable, Iterator, Mapping, Optional, Sequence, Tuple

from ilc_formats.parameter_files import ParameterError


class ParameterType(enum.Enum):
    BOOL = "bool"
    INTEGER = "integer"
    DOUBLE = "double"
    STRING = "string"
    BOOL_ARRAY = "bool[]"
    INTEGER_ARRAY = "integer[]"
    DOUBLE_ARRAY = "double[]"
    STRING_ARRAY = "string[]"
    NUMBER_OR_LIST = "double or double[]"

    @property
    def is_array(self) -> bool:
        return self.value.endswith("[]")


class _Marker:
    def __init__(self, name: str):
        self._name = name

    def __repr__(self) -> str:
        return self._name


REQUIRED = _Marker("REQUIRED")
FROM_NODE = _Marker("FROM_NODE")

_SCALAR_CHECKS = {
    ParameterType.BOOL: lambda v: isinstance(v, bool),
    ParameterType.INTEGER: lambda v: isinstance(v, int) and not isinstance(v, bool),
    ParameterType.DOUBLE: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    ParameterType.STRING: lambda v: isinstance(v, str),
}
_ELEMENT_TYPES = {ParameterType.BOOL_ARRAY: ParameterType.BOOL,
                  ParameterType.INTEGER_ARRAY: ParameterType.INTEGER,
                  ParameterType.DOUBLE_ARRAY: ParameterType.DOUBLE,
                  ParameterType.STRING_ARRAY: ParameterType.STRING,
                  ParameterType.NUMBER_OR_LIST: ParameterType.DOUBLE}


def infer_type(value: Any) -> ParameterType:
    """The parameter type of a default value (a float list is DOUBLE_ARRAY, an empty list must
    be typed)."""
    for kind in (ParameterType.BOOL, ParameterType.INTEGER, ParameterType.DOUBLE,
                 ParameterType.STRING):
        if _SCALAR_CHECKS[kind](value) and not (kind is ParameterType.DOUBLE
                                                and isinstance(value, int)):
            return kind
    if isinstance(value, (list, tuple)) and value:
        element = infer_type(value[0])
        return {ParameterType.BOOL: ParameterType.BOOL_ARRAY,
                ParameterType.INTEGER: ParameterType.INTEGER_ARRAY,
                ParameterType.DOUBLE: ParameterType.DOUBLE_ARRAY,
                ParameterType.STRING: ParameterType.STRING_ARRAY}[element]
    raise ValueError(f"cannot infer a parameter type from {value!r}: give type=")


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """One parameter of a node. ``choices`` for strings (each element of a string array),
    ``minimum``/``maximum`` for numbers (each element of an array); ``unbounded`` lets a number be
    +inf, meaning "no limit" (``.inf`` in YAML: a parameter needs a value, and an empty list or
    ``null`` does not survive a ``ros2 param dump`` round trip); ``read_only`` False means the
    node accepts a change at run time (``ros2 param set``), checked the same way."""

    name: str
    default: Any
    description: str
    type: Optional[ParameterType] = None
    choices: Tuple[str, ...] = ()
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    unbounded: bool = False
    read_only: bool = True

    def __post_init__(self):
        if self.type is None:
            if self.default is REQUIRED or self.default is FROM_NODE:
                raise ValueError(f"parameter {self.name}: a {self.default!r} entry needs type=")
            object.__setattr__(self, "type", infer_type(self.default))
        if isinstance(self.default, tuple):
            object.__setattr__(self, "default", list(self.default))
        object.__setattr__(self, "choices", tuple(self.choices))

    @property
    def has_default(self) -> bool:
        return self.default is not REQUIRED and self.default is not FROM_NODE

    def constraints(self) -> str:
        """The constraints in words, for descriptors and --help."""
        parts = []
        if self.choices:
            parts.append("one of " + ", ".join(self.choices))
        if self.unbounded:
            parts.append(".inf: no limit")
        if self.minimum is not None and self.maximum is not None:
            parts.append(f"in [{self.minimum:g}, {self.maximum:g}]")
        elif self.minimum is not None:
            parts.append(f">= {self.minimum:g}")
        elif self.maximum is not None:
            parts.append(f"<= {self.maximum:g}")
        return "; ".join(parts)

    def check(self, value: Any, source: str = "parameters") -> Any:
        """``value`` in its canonical Python form (lists, floats for doubles), or
        ParameterError."""
        where = f"{source}: parameter {self.name!r}"
        kind = self.type
        if kind.is_array or kind is ParameterType.NUMBER_OR_LIST:
            if (kind is ParameterType.NUMBER_OR_LIST
                    and _SCALAR_CHECKS[ParameterType.DOUBLE](value)):
                items, scalar = [value], True
            elif isinstance(value, (list, tuple)) or hasattr(value, "typecode"):
                items, scalar = list(value), False
            else:
                raise ParameterError(f"{where} must be {_article(kind)}, got {value!r}")
            element = _ELEMENT_TYPES[kind]
            if not all(_SCALAR_CHECKS[element](item) for item in items):
                raise ParameterError(f"{where} must be {_article(kind)}, got {value!r}")
            if element is ParameterType.DOUBLE:
                items = [float(item) for item in items]
            for item in items:
                self._check_one(item, where)
            return items[0] if scalar else items
        if not _SCALAR_CHECKS[kind](value):
            raise ParameterError(f"{where} must be {_article(kind)}, got {value!r}")
        if kind is ParameterType.DOUBLE:
            value = float(value)
        self._check_one(value, where)
        return value

    def _check_one(self, value: Any, where: str) -> None:
        if (isinstance(value, float) and not math.isfinite(value)
                and not (self.unbounded and value == math.inf)):
            raise ParameterError(f"{where} must be finite"
                                 f"{' or .inf (no limit)' if self.unbounded else ''}, "
                                 f"got {value!r}")
        if self.choices and value not in self.choices:
            raise ParameterError(f"{where} is {value!r}; expected one of {list(self.choices)}")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if self.minimum is not None and value < self.minimum:
                raise ParameterError(f"{where} must be >= {self.minimum:g}, got {value!r}")
            if self.maximum is not None and value > self.maximum:
                raise ParameterError(f"{where} must be <= {self.maximum:g}, got {value!r}")


def _article(kind: ParameterType) -> str:
    text = kind.value
    return ("an " if text[0] in "aeiou" else "a ") + text


class ParameterTable:
    """The parameters of one node, in declaration order."""

    def __init__(self, node_name: str, specs: Iterable[ParameterSpec]):
        self.node_name = node_name
        self.specs: Tuple[ParameterSpec, ...] = tuple(specs)
        self._by_name: Dict[str, ParameterSpec] = {}
        for spec in self.specs:
            if spec.name in self._by_name:
                raise ValueError(f"parameter {spec.name} is in the table of {node_name} twice")
            self._by_name[spec.name] = spec

    def __iter__(self) -> Iterator[ParameterSpec]:
        return iter(self.specs)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> ParameterSpec:
        return self._by_name[name]

    def __add__(self, other: "ParameterTable") -> "ParameterTable":
        return ParameterTable(self.node_name, self.specs + tuple(other.specs))

    @property
    def names(self) -> Tuple[str, ...]:
        return tuple(self._by_name)

    def unknown(self, names: Iterable[str]) -> list:
        """Names that are no parameter of this table (typos, keys meant for another node),
        leaving out what every rclpy node knows without declaring it."""
        return sorted(name for name in names
                      if name not in self._by_name and name not in ROS_NODE_PARAMETERS
                      and not name.startswith("qos_overrides."))

    def values(self, given: Mapping[str, Any], source: str = "parameters") -> Dict[str, Any]:
        """What a node started with ``given`` (flat dotted names) sees: every entry checked, the
        defaults filled in; FROM_NODE entries only when given. ParameterError names the first
        problem: a required one missing, a wrong type, a value out of range."""
        values: Dict[str, Any] = {}
        for spec in self.specs:
            if spec.name in given:
                values[spec.name] = spec.check(given[spec.name], source)
            elif spec.default is REQUIRED:
                raise ParameterError(f"{source}: parameter {spec.name!r} is required "
                                     f"({spec.description})")
            elif spec.has_default:
                values[spec.name] = spec.check(spec.default, source)
        return values

    def help_text(self) -> str:
        """The table for a node's --help: name, type, default, description, constraints."""
        lines = []
        for spec in self.specs:
            default = ("(required)" if spec.default is REQUIRED
                       else "(from the node)" if spec.default is FROM_NODE
                       else repr(spec.default))
            mutable = "" if spec.read_only else ", settable at run time"
            constraints = spec.constraints()
            lines.append(f"  {spec.name} ({spec.type.value}{mutable}) = {default}")
            lines.append(f"      {spec.description}{'; ' + constraints if constraints else ''}")
        return "\n".join(lines)


# Declared by rclpy itself, or read by it from overrides: never a typo.
ROS_NODE_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})


def table(node_name: str, *specs: ParameterSpec) -> ParameterTable:
    return ParameterTable(node_name, specs)


def sections(names: Sequence[str]) -> list:
    """The top-level sections of dotted names, for messages ('controller', 'reference', ...)."""
    return sorted({name.split(".")[0] for name in names})
