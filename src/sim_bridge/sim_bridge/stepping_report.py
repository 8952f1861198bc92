"""What the simulator node reports about itself, without ROS: the stepping window behind
/diagnostics, and the checks of a ~/reset request. The node turns these into messages."""

from __future__ import annotations

import dataclasses
import time
from typing import Dict, Mapping, Optional, Sequence, Tuple

from .errors import SimulatorInputError


@dataclasses.dataclass(frozen=True)
class SteppingWindow:
    """The counters at the start of a diagnostics window (wall time, steps, callback time)."""

    wall: float
    steps: int
    busy_seconds: float


def stepping_values(window: SteppingWindow, *, steps: int, callback_seconds: float,
                    overruns: int, missed_ticks: int, rejected_commands: int, stepping_mode: str,
                    paused: bool, sim_time: float, time_step: float,
                    now: Optional[float] = None) -> Tuple[Dict[str, object], SteppingWindow]:
    """The key-values of one /diagnostics status, and the next window. The rate is over the
    window; the callback time per step too (command read, step, publish): with the rate, the
    share of a lockstep loop the simulator itself takes."""
    wall = time.monotonic() if now is None else now
    rate = (steps - window.steps) / max(wall - window.wall, 1e-9)
    callback_micros = ((callback_seconds - window.busy_seconds) / (steps - window.steps) * 1e6
                       if steps > window.steps else 0.0)
    values = {"stepping_mode": stepping_mode, "paused": paused, "sim_time": sim_time,
              "steps": steps, "steps_per_wall_second": round(rate, 1),
              "real_time_factor": round(rate * time_step, 4),
              "callback_us_per_step": round(callback_micros, 1),
              "overruns": overruns, "missed_ticks": missed_ticks,
              "rejected_commands": rejected_commands}
    return values, SteppingWindow(wall, steps, callback_seconds)


def reset_targets(names: Sequence[str], positions: Sequence[float],
                  velocities: Sequence[float]) -> Tuple[Mapping[str, float],
                                                        Optional[Mapping[str, float]]]:
    """(positions, velocities or None) by joint name of a ~/reset request; SimulatorInputError
    naming what is wrong (lengths that differ, a joint named twice)."""
    names = list(names)
    if len(positions) != len(names):
        raise SimulatorInputError(f"reset: {len(names)} joint_names but {len(positions)} "
                                  "positions")
    if len(velocities) not in (0, len(names)):
        raise SimulatorInputError(f"reset: {len(names)} joint_names but {len(velocities)} "
                                  "velocities (give none for zero)")
    if len(set(names)) != len(names):
        raise SimulatorInputError(f"reset: a joint is named twice in {names}")
    return (dict(zip(names, positions)),
            dict(zip(names, velocities)) if len(velocities) else None)
