"""What the controller commands between two trials: the arm held where the last trial left it.

Between the end of a trial (complete or aborted) and the start of the next, while the bag is
written and the learner learns from it and serves the next memory, a robot that is commanded
nothing is unheld: a torque-controlled arm falls under gravity once its driver's command timeout
drops the last effort to zero (the simulator's ``command_timeout`` does the same). Answering each
joint state, ``between_trials.mode`` sends instead:

* ``hold``: the feedback law's PD (its modelled gravity included, if it has one) towards a fixed
  position at rest, without feedforward, within the effort limit: the reference's last sample
  after a complete trial, the last position measured where a trial was aborted (or, when it
  measured none after the robot may have moved, the first position seen after it);
* ``zero``: zero effort (an arm that holds itself: brakes, springs, a driver's own hold);
* ``none``: nothing (as before: the robot's own timeout decides).

Nothing is commanded before the first trial (nothing was commanded yet), nor after an abort that
says the feedback cannot be trusted (the watchdog: joint states stopped, a tracking error beyond
``watchdog.max_position_error``, a state not finite or lacking a joint): a PD acting on states
that stopped, or pulling an arm that is not where it should be (an obstacle, a law gone unstable)
back to where it was, is what must not happen then. That trial's one zero command and then
silence leave the arm to the robot's own safety (its brakes, its driver's timeout), as before.

Two rules keep the trials exactly what they were:

* pace: a command at most every half control period of wall time. A robot on its own clock sends
  a state a period, and each is answered; a lockstep simulator, which steps only when commanded,
  answers at once, so its state is left unanswered and it waits, frozen, as it did before, instead
  of racing through simulated time on a core the bag writer and the learner need;
* hand-over: when the next trial takes the robot (the reset, the move, or its first sample), the
  hold stops and the trial waits for the state that answers the last command sent (stamped later
  than that command), for at most ``answer_timeout`` s: no command is left in flight to step a
  lockstep simulator after its exact reset, and the trial's first state is one nobody answered.

The joint states may be a joint_state_broadcaster's: any order, joints of no interest (only the
law's own must be there and finite), no velocities (derived as in a trial, joint_state_input.py,
from the first state after the hold began: that one at 0 rad/s). No rclpy here.
"""

from __future__ import annotations

import enum
import time
from typing import Optional, Sequence

import numpy as np

from .feedback_law import FeedbackLaw
from .joint_state_input import BackwardDifference
from .trial_loop import TrialAborted, joint_indices

PACE = 0.5  # of the control period: the shortest wall time between two commands between trials


class BetweenTrialsMode(enum.StrEnum):
    HOLD = "hold"
    ZERO = "zero"
    NONE = "none"


BETWEEN_TRIALS_MODES = tuple(mode.value for mode in BetweenTrialsMode)


class BetweenTrials:
    """The commands between trials, one per joint state (see the module's docstring)."""

    def __init__(self, mode: BetweenTrialsMode, sample_period: float, answer_timeout: float,
                 clock=time.monotonic):
        self.mode = BetweenTrialsMode(mode)
        self._min_interval, self.answer_timeout, self._clock = (PACE * sample_period,
                                                                float(answer_timeout), clock)
        self._law: Optional[FeedbackLaw] = None
        self.target: Optional[np.ndarray] = None   # tracked joints' position held (hold mode)
        self._target_from_next_state = False
        self.commanding = False
        self._names_seen = None
        self._tracked_index = self._fed_back_index = None
        # stamp of the last command sent (trial or hold)
        self._last_command_ns: Optional[int] = None
        self._last_command_at = -np.inf                  # its wall time
        self._newest_state_ns: Optional[int] = None     # of the states received since that command
        self._handing_over_since: Optional[float] = None
        self.commands_sent = 0                           # by the hold (or zero) since start-up
        # velocities of states without any (joint_state_input.py), restarted by each hold
        self._derivation = BackwardDifference(sample_period)

    # ------------------------------------------------------------------ the trial sequence's side
    def commanded(self, stamp_ns: int) -> None:
        """A command answering the state stamped ``stamp_ns`` was sent (by the trial or by
        this)."""
        self._last_command_ns, self._last_command_at = int(stamp_ns), self._clock()
        self._newest_state_ns = None  # the states before it answer nothing of it

    def hold(self, law: FeedbackLaw, position: Optional[Sequence[float]] = None) -> None:
        """Command from the next state on, holding ``position`` (tracked joints; None: where the
        arm is at the next state) with ``law``; nothing in mode none."""
        self._law, self._names_seen = law, None
        self._derivation.restart()
        if position is not None:
            self.target, self._target_from_next_state = np.array(position, dtype=float), False
        else:
            self._target_from_next_state = True
        self.commanding, self._handing_over_since = self.mode is not BetweenTrialsMode.NONE, None

    def resume(self) -> None:
        """Command again what was held before :meth:`stop` (a trial that ended before it took the
        robot); nothing if nothing was held."""
        if self._law is not None and (self.target is not None or self._target_from_next_state):
            self.commanding = self.mode is not BetweenTrialsMode.NONE
        self._handing_over_since = None
        self._derivation.restart()  # the states while stopped were not differenced

    def release(self) -> None:
        """Nothing more until the next trial has ended: the feedback cannot be trusted."""
        self.commanding, self.target, self._target_from_next_state = False, None, False
        self._handing_over_since = None

    def stop(self) -> None:
        """The next trial takes the robot: no more commands; :meth:`handed_over` says when it
        may."""
        self.commanding, self._handing_over_since = False, self._clock()

    def handed_over(self) -> bool:
        """True once the last command sent has been answered by a later state (or none was sent, or
        ``answer_timeout`` passed since :meth:`stop`): nothing of ours is in flight."""
        if self._last_command_ns is None:
            return True
        if self._newest_state_ns is not None and self._newest_state_ns > self._last_command_ns:
            return True
        since = self._handing_over_since
        return since is not None and self._clock() - since > self.answer_timeout

    # ------------------------------------------------------------------ per joint state
    def answer(self, stamp_ns: int, names: Sequence[str], positions,
               velocities) -> Optional[np.ndarray]:
        """The command for a joint state received between trials (actuated joints' order), or None:
        nothing to command, too soon after the last command (PACE), or a state it cannot use (a
        joint missing, a value not finite)."""
        stamp_ns = int(stamp_ns)
        if self._newest_state_ns is None or stamp_ns > self._newest_state_ns:
            self._newest_state_ns = stamp_ns
        if not self.commanding:
            return None
        positions, velocities = (np.asarray(positions, dtype=float),
                                 np.asarray(velocities, dtype=float))
        if positions.size != len(names):
            return None
        if velocities.size == 0:  # every state of the hold is differenced, answered or not
            velocities = self._derivation.velocities(stamp_ns, names, positions)
        elif velocities.size != len(names):
            return None
        now = self._clock()
        if now - self._last_command_at < self._min_interval:
            return None
        law = self._law
        if names is not self._names_seen:
            try:
                self._tracked_index, self._fed_back_index = joint_indices(law, list(names))
            except TrialAborted:
                return None
            self._names_seen = names
        tracked, fed_back = self._tracked_index, self._fed_back_index
        used = (positions[tracked], velocities[tracked], positions[fed_back],
                velocities[fed_back])
        if not all(np.all(np.isfinite(values)) for values in used):
            return None  # the law's joints only: another joint's NaN is none of its business
        n = law.n_joints
        if self.mode is BetweenTrialsMode.ZERO:
            command = np.zeros(n)
        else:
            q = used[0]
            if self._target_from_next_state:
                self.target, self._target_from_next_state = q.copy(), False
            rest = np.zeros(n)
            feedback, command = np.empty(n), np.empty(n)
            law.compute(self.target, rest, q, used[1], used[2], used[3], rest, feedback, command)
        self.commanded(stamp_ns)
        self.commands_sent += 1
        return command
