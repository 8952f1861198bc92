"""ROS 2 parameter files, read the way a node reads them, without a ROS graph.

A parameter file maps node names (or the wildcard ``/**``) to
``ros__parameters``; nested mappings are namespaces, so ``law: {alpha: {gain:
0.25}}`` is the parameter ``law.alpha.gain``. Values must be what a ROS 2
parameter can hold (bool, int, float, string, or a homogeneous list of one of
those), so a file that works here also works with ``--ros-args --params-file``.

The scenario builders take the flat mapping this module returns, whether it
came from a file (``ilc analyze``) or from a node's declared parameters.
"""

from __future__ import annotations

import functools
import math
import pathlib
import re
from typing import Any, Iterable, Mapping, Optional

import yaml

from ilc_formats.errors import ILCInputError

WILDCARD = "/**"


@functools.lru_cache(maxsize=None)
def _section_pattern(key: str) -> "re.Pattern":
    """rcl's rule for a section key: a fully qualified node name in which '/**' stands for any
    number of namespace tokens (none included) and '*' for one token, or part of one."""
    key = key if key.startswith("/") else "/" + key
    pattern = ""
    for part in re.split(r"(/\*\*|\*)", key):
        if part == "/**":
            pattern += r"(/[^/]+)*"
        elif part == "*":
            pattern += r"[^/]*"
        else:
            pattern += re.escape(part)
    return re.compile(pattern + r"\Z")


def section_applies(key: str, node: str) -> bool:
    """Whether the section ``key`` of a parameter file configures the node ``node`` (its fully
    qualified name, '/ns/name', or a bare name for the root namespace), as rcl decides it:
    ``/**`` matches every node, ``/**/sim_bridge`` the sim_bridge of any namespace."""
    node = node if node.startswith("/") else "/" + node
    return bool(_section_pattern(key).match(node))


class ParameterError(ILCInputError):
    """A parameter is missing, of the wrong type, or out of range."""


def _check_value(key: str, value: Any, source: str) -> Any:
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, list):
        if not value:
            return value
        kinds = {bool if isinstance(item, bool)
                 else float if isinstance(item, (int, float)) else type(item)
                 for item in value}
        if len(kinds) != 1 or not kinds <= {bool, float, str}:
            raise ParameterError(
                f"{source}: parameter {key!r} is a list of mixed or unsupported types "
                f"({sorted(kind.__name__ for kind in kinds)}); "
                "ROS 2 parameters hold homogeneous lists only")
        if kinds == {float} and any(isinstance(item, float) for item in value):
            return [float(item) for item in value]
        return value
    raise ParameterError(
        f"{source}: parameter {key!r} has type {type(value).__name__}, "
        "which a ROS 2 parameter cannot hold")


def flatten(parameters: Mapping[str, Any], source: str = "parameters", prefix: str = "") -> dict:
    """Nested mappings -> {'a.b.c': value}, checking every value is a valid ROS 2 parameter."""
    flat = {}
    for key, value in parameters.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, source, name + "."))
        else:
            flat[name] = _check_value(name, value, source)
    return flat


def nest(flat: Mapping[str, Any]) -> dict:
    """{'a.b.c': value} -> nested mappings, the inverse of :func:`flatten`."""
    nested: dict = {}
    for key, value in sorted(flat.items()):
        *parents, leaf = key.split(".")
        section = nested
        for parent in parents:
            section = section.setdefault(parent, {})
        section[leaf] = value
    return nested


def parameter_file_text(flat: Mapping[str, Any], header: str = "", node: str = WILDCARD) -> str:
    """A parameter file for ``node`` holding ``flat`` (checked as ROS 2 parameters), ``header`` as
    its leading comment block."""
    checked = {key: _check_value(key, value, "parameters to write") for key, value in flat.items()}
    comment = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comment + yaml.safe_dump({node: {"ros__parameters": nest(checked)}}, sort_keys=False,
                                    default_flow_style=None, width=120)


def load_parameter_file(path, node_name: Optional[str] = None) -> dict:
    """Read a ROS 2 parameter file into a flat {dotted name: value} mapping.

    With ``node_name`` (fully qualified, or bare for the root namespace) only
    the sections that apply to that node are merged, in file order, the way rcl
    applies them (``/**``, ``/**/name``, ``/ns/name``, ...). Without it every
    section is merged in file order, which is what a scenario file that
    configures several nodes needs.
    """
    path = pathlib.Path(path)
    source = str(path)
    try:
        document = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"parameter file {source} does not exist") from None
    except yaml.YAMLError as error:
        raise ParameterError(f"{source}: not valid YAML: {error}") from None
    if not isinstance(document, Mapping) or not document:
        raise ParameterError(f"{source}: expected a mapping of node names to ros__parameters")
    merged: dict = {}
    for section_name, section in document.items():
        if node_name is not None and not section_applies(str(section_name), node_name):
            continue
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ParameterError(
                f"{source}: section {section_name!r} has no 'ros__parameters' mapping")
        parameters = section["ros__parameters"]
        if not isinstance(parameters, Mapping):
            raise ParameterError(f"{source}: {section_name}.ros__parameters is not a mapping")
        merged.update(flatten(parameters, source))
    return merged


def _exponent_hint(value) -> str:
    """YAML 1.1 (PyYAML) reads an exponent without a dot, 1e-6, as a string: say how to write
    it."""
    if isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            return ""
        mantissa, exponent_mark, exponent = value.strip().lower().partition("e")
        if math.isfinite(number) and exponent_mark and "." not in mantissa:
            return f" (YAML reads {value} as a string: write {mantissa}.0e{exponent})"
    return ""


class Parameters:
    """Typed access to a flat parameter mapping, with errors that name the key.

    ``prefix`` scopes lookups: ``Parameters(flat).section('law.alpha')``.
    """

    def __init__(self, flat: Mapping[str, Any], source: str = "parameters", prefix: str = ""):
        self._flat = dict(flat)
        self.source = source
        self.prefix = prefix

    def _key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def as_dict(self) -> dict:
        """Every value under this section, by its full dotted name."""
        start = self.prefix + "." if self.prefix else ""
        return {key: value for key, value in self._flat.items() if key.startswith(start)}

    def section(self, name: str) -> "Parameters":
        return Parameters(self._flat, self.source, self._key(name))

    def has(self, name: str) -> bool:
        key = self._key(name)
        return key in self._flat or any(other.startswith(key + ".") for other in self._flat)

    def names(self) -> list:
        """Direct children of this section (parameters and sub-sections)."""
        start = self.prefix + "." if self.prefix else ""
        children = {key[len(start):].split(".")[0] for key in self._flat if key.startswith(start)}
        return sorted(children)

    def _missing(self, name: str):
        return ParameterError(f"{self.source}: parameter {self._key(name)!r} is required")

    def raw(self, name: str, default: Any = ...) -> Any:
        key = self._key(name)
        if key in self._flat:
            return self._flat[key]
        if default is ...:
            raise self._missing(name)
        return default

    def string(self, name: str, default: Any = ...,
               choices: Optional[Iterable[str]] = None) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be a string, got {value!r}")
        if choices is not None and value not in tuple(choices):
            raise ParameterError(
                f"{self.source}: parameter {self._key(name)!r} is {value!r}; "
                f"expected one of {sorted(choices)}")
        return value

    def number(self, name: str, default: Any = ..., minimum: Optional[float] = None,
               maximum: Optional[float] = None, strictly_positive: bool = False) -> float:
        value = self.raw(name, default)
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value)):
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be a finite number, got {value!r}"
                                 + _exponent_hint(value))
        value = float(value)
        if strictly_positive and value <= 0:
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be positive, got {value}")
        if minimum is not None and value < minimum:
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be <= {maximum}, got {value}")
        return value

    def integer(self, name: str, default: Any = ..., minimum: Optional[int] = None) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be an integer, got {value!r}")
        if minimum is not None and value < minimum:
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be >= {minimum}, got {value}")
        return value

    def boolean(self, name: str, default: Any = ...) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be true or false, got {value!r}")
        return value

    def numbers(self, name: str, default: Any = ..., length: Optional[int] = None) -> list:
        value = self.raw(name, default)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [float(value)]
        if not isinstance(value, list) or any(isinstance(item, bool)
                                              or not isinstance(item, (int, float))
                                              for item in value):
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be a list of numbers, got {value!r}")
        if not all(math.isfinite(item) for item in value):
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"has a non-finite value: {value}")
        if length is not None and len(value) != length:
            raise ParameterError(
                f"{self.source}: parameter {self._key(name)!r} needs {length} values "
                f"(one per joint), got {len(value)}")
        return [float(item) for item in value]

    def strings(self, name: str, default: Any = ...) -> list:
        value = self.raw(name, default)
        if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
            raise ParameterError(f"{self.source}: parameter {self._key(name)!r} "
                                 f"must be a list of strings, got {value!r}")
        return list(value)

    def per_joint(self, name: str, n_joints: int, default: Any = ...) -> list:
        """One number for all joints, or a list with one per joint."""
        value = self.raw(name, default)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return [float(value)] * n_joints
        return self.numbers(name, default, length=n_joints)

    def unused(self, used_prefixes: Iterable[str]) -> list:
        """Keys under this section not covered by any of ``used_prefixes`` (for typo warnings)."""
        start = self.prefix + "." if self.prefix else ""
        prefixes = tuple(start + prefix for prefix in used_prefixes)
        return sorted(key for key in self._flat if key.startswith(start)
                      and not any(key == prefix or key.startswith(prefix + ".")
                                  for prefix in prefixes))
