"""Narrowing a filter-pair law's learning bandwidth, for the divergence guard.

A filter-pair law learns memory_{k+1} = M[memory_k] + L[signal_k]; the band it learns is where
M passes (beta's cut-off in the De Luca papers, B's band in Kavli's). The guard narrows it
with a zero-phase low pass Q after both filters, memory_{k+1} = Q(M[memory_k] + L[signal_k]):
the Q-filter of the ILC literature. Its contraction is |Q| |M - L P|, so above Q's cut-off the
iteration contracts whatever the plant does there (an unmodelled mode, a delay), at the price of
not learning that band. The n-th narrowing puts Q's cut-off at factor^n times the law's own
bandwidth (M's -3 dB frequency, or Nyquist when M passes everything, as beta = 1 does).

A law under a floor-reaching wrapper (``floor.strategy``) is narrowed inside it: the wrapper
stays around the narrowed law and keeps its schedule.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ilc_core import filters, systems
from ilc_core.laws import FilterPairLaw
from ilc_core.laws.base import PerJoint
from ilc_core.laws.floor_reaching import FloorReaching, unwrapped

Q_ORDER = 2  # Butterworth, applied forwards and backwards: |Q|^2, -6 dB at the cut-off


def is_narrowable(law) -> bool:
    return isinstance(unwrapped(law), FilterPairLaw)


def law_bandwidth_hz(law, sample_period: float, joints) -> float:
    """The band the law learns: the lowest -3 dB frequency of M over the joints (Nyquist if
    none)."""
    law = unwrapped(law)
    nyquist = 0.5 / sample_period
    freqs = np.linspace(0.0, nyquist, 4001)
    lowest = nyquist
    for joint in joints:
        gain = np.abs(filters.as_filter(law.memory_filter.for_joint(joint))
                      .frequency_response(freqs, sample_period))
        below = np.nonzero(gain < gain[0] / math.sqrt(2.0))[0]
        if below.size:
            lowest = min(lowest, float(freqs[below[0]]))
    return lowest


def q_filter(cutoff_hz: float) -> filters.Filter:
    """The zero-phase Butterworth low pass of the guard."""
    omega = 2.0 * math.pi * float(cutoff_hz)
    if Q_ORDER != 2:
        raise NotImplementedError
    return filters.zero_phase(systems.TransferFunction([omega ** 2],
                                                       [1.0, math.sqrt(2.0) * omega, omega ** 2]))


def _cascaded(per_joint: PerJoint, q: filters.Filter):
    if per_joint.mapping is None:
        return filters.Cascade(filters.as_filter(per_joint.shared), q)
    return {joint: filters.Cascade(filters.as_filter(value), q)
            for joint, value in per_joint.mapping.items()}


def narrowed(law, cutoff_hz: float):
    """``law`` with Q(cutoff_hz) after both of its filters (the paper's name is kept)."""
    if isinstance(law, FloorReaching):
        return law.around(narrowed(law.inner, cutoff_hz))
    q = q_filter(cutoff_hz)
    return FilterPairLaw(law.form, _cascaded(law.memory_filter, q),
                         _cascaded(law.learning_filter, q))


def narrowed_cutoff_hz(base_bandwidth_hz: float, factor: float,
                       narrowings: int) -> Optional[float]:
    """Q's cut-off after ``narrowings`` narrowings (None: none yet, the law as configured)."""
    return None if narrowings <= 0 else base_bandwidth_hz * factor ** narrowings
