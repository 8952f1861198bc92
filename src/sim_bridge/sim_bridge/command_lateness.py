"""How the effort commands of a realtime run answered the states published: on time, late or
missed. No rclpy here; the node feeds it (``SimulatorNode.command_lateness``, realtime only).

In realtime the simulator steps on every tick whether a command came or not, and a command
answers the state whose stamp it carries (effort_commands are stamped with the state they
answer). For state k, published at the end of step k, the command answering it is

* on time: it arrives before step k+1 starts (no newer state was published yet), so step k+1
  uses it, as a lockstep step would;
* late: it arrives after step k+1 started (a newer state was published), so step k+1 ran with the
  held, previous command; it still acts from its arrival on;
* missed: it never arrives, or it arrives when state k is older than the command timeout (in
  simulation time), when the simulator would drop a command of that age in lockstep.

Counted per epoch, from one ~/reset to the next (a trial: the reset state is its sample 0).
The samples of an epoch are the states from the first answered to the last answered (the states
before a controller answers and after it stops are counted apart, as leading and trailing), so
``on_time + late + missed == samples`` always; a trial whose controller commands nothing between
trials (between_trials.mode none) has exactly its own samples in its epoch. A second answer to
one state (duplicate) and an answer to a stamp never published here or no longer remembered
(unmatched; a stamp is remembered while younger than twice the timeout) are counted, and change
nothing else.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Dict, Optional, Tuple

Stamp = Tuple[int, int]  # (sec, nanosec) as on the wire

MIN_REMEMBERED = 256     # states remembered at least, whatever the timeout
NO_TIMEOUT_REMEMBERED = 4096  # states remembered when commands never time out


@dataclasses.dataclass(frozen=True)
class LatenessCounts:
    """One epoch's counts (see the module's docstring)."""

    states: int               # published in the epoch
    on_time: int
    late: int
    missed: int               # unanswered within the samples, plus too_late
    too_late: int             # answered after the command timeout (counted in missed)
    leading_unanswered: int   # published before the first answer
    trailing_unanswered: int  # published after the last answer (in flight, or nobody answers)
    duplicates: int
    unmatched: int

    @property
    def samples(self) -> int:
        """The states from the first answered to the last answered."""
        return self.on_time + self.late + self.missed


class _Epoch:
    def __init__(self):
        self.published = 0
        self.on_time = self.late = self.too_late = self.duplicates = self.unmatched = 0
        self.first: Optional[int] = None  # index of the first and last state answered
        self.last: Optional[int] = None

    def counts(self) -> LatenessCounts:
        answered = self.on_time + self.late + self.too_late
        span = 0 if self.first is None else self.last - self.first + 1
        return LatenessCounts(
            states=self.published, on_time=self.on_time, late=self.late,
            missed=span - answered + self.too_late, too_late=self.too_late,
            leading_unanswered=self.published if self.first is None else self.first,
            trailing_unanswered=0 if self.last is None else self.published - self.last - 1,
            duplicates=self.duplicates, unmatched=self.unmatched)


class CommandLateness:
    """Counts the answers to the states of each epoch. ``time_step``: the control period (s);
    ``command_timeout``: the simulator's (s of simulation time, <= 0: never)."""

    def __init__(self, time_step: float, command_timeout: float):
        if not time_step > 0:
            raise ValueError(f"time_step must be > 0 s, got {time_step!r}")
        # a late answer is older by whole periods: compare in periods, no float stamps
        self._timeout_periods = (math.inf if command_timeout <= 0
                                 else command_timeout / time_step * (1.0 + 1e-9))
        self._remembered = (NO_TIMEOUT_REMEMBERED if command_timeout <= 0 else
                            max(MIN_REMEMBERED, math.ceil(2 * self._timeout_periods)))
        self.last_epoch: Optional[LatenessCounts] = None  # the epoch before the current one
        self.resets = -1  # new_epoch counts the first epoch too
        self._closed_late = self._closed_missed = 0
        self.new_epoch()

    def new_epoch(self) -> None:
        """A reset: the states published from now on are the next epoch's."""
        self.resets += 1
        if getattr(self, "_epoch", None) is not None:
            self.last_epoch = self._epoch.counts()
            self._closed_late += self.last_epoch.late
            self._closed_missed += self.last_epoch.missed
        self._epoch = _Epoch()
        # stamp -> [index in the epoch, answered]; the oldest forgotten first
        self._states: "collections.OrderedDict[Stamp, list]" = collections.OrderedDict()

    def state_published(self, stamp: Stamp) -> None:
        epoch = self._epoch
        self._states[stamp] = [epoch.published, False]
        epoch.published += 1
        if len(self._states) > self._remembered:
            self._states.popitem(last=False)

    def command_arrived(self, stamp: Stamp) -> None:
        """A command stamped ``stamp`` (the state it answers) was applied."""
        epoch = self._epoch
        entry = self._states.get(stamp)
        if entry is None:
            epoch.unmatched += 1
            return
        index, answered = entry
        if answered:
            epoch.duplicates += 1
            return
        entry[1] = True
        newest = epoch.published - 1
        if newest - index > self._timeout_periods:
            epoch.too_late += 1
        elif index < newest:
            epoch.late += 1
        else:
            epoch.on_time += 1
        epoch.first = index if epoch.first is None else min(epoch.first, index)
        epoch.last = index if epoch.last is None else max(epoch.last, index)

    def counts(self) -> LatenessCounts:
        """The current epoch's counts."""
        return self._epoch.counts()

    @property
    def late_total(self) -> int:
        """Late answers since start, every epoch."""
        return self._closed_late + self._epoch.late

    @property
    def missed_total(self) -> int:
        """Missed samples since start, every epoch."""
        return self._closed_missed + self._epoch.counts().missed

    def diagnostic_values(self) -> Dict[str, int]:
        """The /diagnostics key-values: the current epoch's counts (``epoch_*``) and the totals."""
        values = {f"epoch_{name}": value
                  for name, value in dataclasses.asdict(self.counts()).items()}
        values["epoch_samples"] = self.counts().samples
        values["late_commands"] = self.late_total
        values["missed_commands"] = self.missed_total
        values["resets"] = self.resets
        return values
