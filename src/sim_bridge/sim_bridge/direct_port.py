"""The simulator as a controller's hardware in the same process: ``SimulatorNode.direct_port()``.

A ros2_control controller manager runs its controllers and its hardware components in one update
loop (read the state, update, write the command), without a message between them; the composed
executable (ilc_bringup's sim_and_controller) does the same with this port: the controller's loop
reads the state, writes its command and steps the physics, on the executor's thread. What the port
offers is what ilc_controller's HardwarePort protocol asks for (duck typing: the node packages
never import each other): ``read_state``, ``write_command``, ``step``, ``can_step`` and
``reset``.

The simulator node stays an ordinary node: ~/reset, ~/pause, /diagnostics and its parameters as
before. Once the port is taken it no longer listens to commands on the topics (its command
subscription is removed: one source of commands) and it publishes joint_states and /clock for
observers every ``joint_states.publish_rate`` Hz of simulation time (0: every step) instead of
every step the lockstep protocol needed; the reset state is always published. The lockstep
contract keeps its meaning: a command carries the stamp of the state it answers and is measured
against command_timeout from it, and the physics steps once per command.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Optional, Sequence, Tuple

import numpy as np

from ilc_formats.hardware_reading import JointReading, ResetOutcome
from ilc_formats.stamps import NANOSECONDS

from .errors import SimulatorInputError


def publish_every(rate: float, time_step: float) -> int:
    """Steps between two joint_states at ``rate`` Hz of simulation time (0: every step)."""
    if rate <= 0.0:
        return 1
    return max(1, int(round(1.0 / (rate * time_step))))


@dataclasses.dataclass(frozen=True)
class NodeHooks:
    """What the simulator node hands its port (simulator_node.py)."""

    simulator: object                                   # the ArmSimulator
    published_time: Callable[[], float]                 # clock offset + simulation time
    command_time: Callable[[Tuple[int, int]], Optional[float]]  # a stamp -> its sent time
    advance: Callable[[bool], None]                     # one step; publish joint_states or not
    reset: Callable[[Sequence[str], Sequence[float]], Tuple[bool, str]]
    paused: Callable[[], bool]
    stop_listening: Callable[[], None]                  # remove the command subscription


class DirectPort:
    """The simulator driven by a controller in its process (see the module's docstring)."""

    def __init__(self, hooks: NodeHooks, state_order: Sequence[str], publish_velocity: bool,
                 every: int):
        self._hooks, self._simulator = hooks, hooks.simulator
        names = list(self._simulator.joint_names)
        self.names = tuple(state_order) if state_order else tuple(names)
        # None: the simulator's own order, no indexing per step
        self._index = (None if list(self.names) == names
                       else np.array([names.index(name) for name in self.names]))
        self._publish_velocity = bool(publish_velocity)
        self._no_velocities = np.zeros(0)
        self.every = int(every)
        self._since_published = 0

    def read_state(self) -> JointReading:
        sample, index = self._simulator.state(), self._index
        # joint_states' stamp: split_seconds' rounding, in nanoseconds
        stamp_ns = round(self._hooks.published_time() * NANOSECONDS)
        positions, velocities, efforts = ((sample.positions, sample.velocities, sample.efforts)
                                          if index is None else
                                          (sample.positions[index], sample.velocities[index],
                                           sample.efforts[index]))
        return JointReading(stamp_ns, self.names, positions,
                            velocities if self._publish_velocity else self._no_velocities,
                            efforts)

    def write_command(self, stamp_ns: int, names: Sequence[str], efforts) -> None:
        sent = self._hooks.command_time(divmod(int(stamp_ns), NANOSECONDS))
        self._simulator.set_efforts_by_name(names, efforts, sent)

    def step(self) -> None:
        self._since_published += 1
        publish = self._since_published >= self.every
        if publish:
            self._since_published = 0
        self._hooks.advance(publish)

    def can_step(self) -> bool:
        return not self._hooks.paused()

    def reset(self, names: Sequence[str], positions: Sequence[float]) -> ResetOutcome:
        success, message = self._hooks.reset(names, positions)
        self._since_published = 0  # the reset state was published: the next one every steps on
        return ResetOutcome(success, message, self.read_state())


def open_direct_port(node, hooks: NodeHooks, publish_rate: float) -> DirectPort:
    """The port of the SimulatorNode ``node`` (SimulatorInputError unless it can be driven
    directly: lockstep with effort commands); it stops listening to command topics."""
    if not node.can_be_driven_directly:
        raise SimulatorInputError(
            f"{node.get_name()}: a controller can drive the simulator directly only in lockstep "
            f"with effort commands (stepping_mode {node.stepping_mode}, command.interface "
            f"{node.interface.command_interface})")
    hooks.stop_listening()
    time_step = hooks.simulator.time_step
    every = publish_every(publish_rate, time_step)
    node.get_logger().info(f"driven directly by a controller in this process: joint_states "
                           f"every {every} step(s) ({1.0 / (every * time_step):g} Hz)")
    return DirectPort(hooks, node.interface.state_order, node.interface.publish_velocity, every)
