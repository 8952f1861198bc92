"""The controller's update loop over a direct hardware port (hardware_port.py): what a ros2_control
controller manager does with its hardware components, one cycle per control period: read the
state, let the trial runner compute and write the command, step. No rclpy here.

It keeps the lockstep contract of the topics: the robot steps only when a command answers its
state (one command per state, stamped with it), so a state the runner leaves unanswered (the
hold's pace, the wait for the learner, the end of a trial) leaves the robot waiting, frozen, as
the simulator waits for an effort command. The node calls :meth:`DirectDrive.run` from a steady
timer on the executor's thread; each call runs cycles for at most ``budget`` s of wall time, so
that the executor serves the services (~/abort_trial, ~/pause, ...), the learner's answers and
the timers between two batches. The reset is a direct call too, made at the next batch (as a
service answered later): the robot is reset, its state is sample 0.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Callable, Optional, Sequence, Tuple

import numpy as np

from .hardware_port import HardwarePort

if TYPE_CHECKING:
    from .trial_runner import TrialRunner

# Wall time of cycles per call: the executor's latency for the rest (services, the runner's
# 20 ms tick). Each batch ends with a gap of about half a TICK_SECONDS (the executor's turn,
# the timer's next period): 5 ms batches lost some 3 % of a trial's wall time to them.
BATCH_SECONDS = 0.02
TICK_SECONDS = 0.001   # the node's timer: how soon a command written outside a batch is stepped


class DirectDrive:
    """Cycles of the runner over ``hardware`` (see the module's docstring)."""

    def __init__(self, hardware: HardwarePort, actuated: Sequence[str],
                 clock: Callable[[], float] = time.perf_counter,
                 budget: float = BATCH_SECONDS):
        self.hardware = hardware
        self._actuated = list(actuated)
        self._clock, self._budget = clock, float(budget)
        self._runner: Optional[TrialRunner] = None
        self._step_due = False       # a command answers the state read last: step once
        self._reset: Optional[Tuple[list, list]] = None
        self.steps = 0               # cycles run since start-up

    def attach(self, runner: TrialRunner) -> None:
        """Drive ``runner``; it is offered the robot's current state once (the state the
        simulator publishes at start-up and waits on)."""
        self._runner = runner
        runner.on_reading(self.hardware.read_state())

    # ------------------------------------------------------------------ the runner's port calls
    def write_command(self, stamp: Tuple[int, int], command: np.ndarray) -> None:
        """A command of the runner (the actuated joints' efforts) answering the state stamped
        (sec, nanosec): written now, stepped at once in a batch, else at the next."""
        self.hardware.write_command(stamp[0] * 1_000_000_000 + stamp[1], self._actuated, command)
        self._step_due = True

    def request_reset(self, joint_names: Sequence[str], positions: Sequence[float]) -> None:
        self._reset = (list(joint_names), list(positions))

    def cancel_reset(self) -> None:
        self._reset = None

    # ------------------------------------------------------------------ the loop
    def run(self) -> int:
        """A batch of cycles (the node's timer); the number of steps it made."""
        runner, hardware = self._runner, self.hardware
        if runner is None:
            return 0
        if self._reset is not None:
            names, positions = self._reset
            self._reset = None
            outcome = hardware.reset(names, positions)
            if outcome.success:
                runner.reset_done_directly(outcome.state)
            else:
                runner.reset_failed(outcome.message)
        if not self._step_due or not hardware.can_step():
            return 0  # nothing to answer, or paused: the command waits, as in lockstep
        clock, step, read, on_reading = (self._clock, hardware.step, hardware.read_state,
                                         runner.on_reading)
        deadline, steps = clock() + self._budget, 0
        while self._step_due:
            self._step_due = False
            step()
            steps += 1
            on_reading(read())  # may write the next command (write_command)
            if clock() >= deadline:
                break
        self.steps += steps
        return steps
