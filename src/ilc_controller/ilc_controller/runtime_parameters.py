"""The parameters a user tunes between trials (``node_parameters.RUNTIME_SETTABLE``: the gains,
the effort limit, the error bound). A ``ros2 param set`` is checked at once against the node's
joints (refused with the reason when it does not fit) and applied at the next trial start, so a
trial never changes its law half-way."""

from __future__ import annotations

from typing import Any, Dict, Optional

from ilc_formats.parameter_files import ParameterError

from .node_parameters import RUNTIME_SETTABLE
from .settings import Controller, with_runtime_values


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, "typecode") else value


class RuntimeParameters:
    def __init__(self, node, source: str):
        self._node, self._source = node, source
        self.applied = self.current()

    def current(self) -> Dict[str, Any]:
        """The settable parameters' values on the node now."""
        return {name: _plain(self._node.get_parameter(name).value) for name in RUNTIME_SETTABLE}

    def check(self, controller: Controller, name: str, value) -> Optional[str]:
        """None if ``name`` may become ``value`` (the table checked its type and range),
        else why not."""
        try:
            with_runtime_values(controller, dict(self.current(), **{name: value}), self._source)
        except ParameterError as error:
            return str(error)
        return None

    def apply(self, controller: Controller) -> Optional[Controller]:
        """``controller`` with the changes made since the last call, or None when
        nothing changed."""
        current = self.current()
        if current == self.applied:
            return None
        changed = with_runtime_values(controller, current, self._source)
        self.applied = current
        return changed
