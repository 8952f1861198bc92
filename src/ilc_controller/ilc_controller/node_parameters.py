"""Declaring the controller's parameters (the table of settings.PARAMETERS) on a node."""

from __future__ import annotations

from typing import Any, Dict

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ilc_formats.parameter_files import ParameterError

from .settings import BOOL, DOUBLE, DOUBLES, INTEGER, PARAMETERS, STRING, STRINGS

_TYPES = {STRING: Parameter.Type.STRING, STRINGS: Parameter.Type.STRING_ARRAY, DOUBLE: Parameter.Type.DOUBLE,
          DOUBLES: Parameter.Type.DOUBLE_ARRAY, INTEGER: Parameter.Type.INTEGER, BOOL: Parameter.Type.BOOL}


def declare_controller_parameters(node: Node) -> Dict[str, Any]:
    """Declare the table of settings.PARAMETERS (read-only); return the values that are set."""
    flat = {}
    for name, (default, description) in PARAMETERS.items():
        value = _TYPES[default] if isinstance(default, str) and default in _TYPES else default
        # Numbers "per joint (or one for all)" may be a list or a single value, integers written
        # for doubles too: checked by the settings builders instead of by type.
        loose = value in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY) or (
            isinstance(value, list) and value and isinstance(value[0], float))
        value = None if value in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY) else value
        try:
            node.declare_parameter(name, value, ParameterDescriptor(description=description, read_only=True,
                                                                    dynamic_typing=loose))
        except ParameterException as error:
            raise ParameterError(f"parameter {name} ({description}): {error}") from None
        try:
            value = node.get_parameter(name).value
        except ParameterUninitializedException:
            continue  # declared by type, not given: "unset" has a meaning (see the table)
        if value is None:
            continue
        flat[name] = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "typecode") else value
    return flat
