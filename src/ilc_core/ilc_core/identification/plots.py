"""The picture of an identification: per joint the H1 magnitude and phase with a
three-standard-error band, the ARX fit over it, and the coherence with the threshold from which the
data inform."""

from __future__ import annotations

import pathlib
from typing import Optional

import numpy as np

from ilc_core.identification.from_trials import LearnedSignal
from ilc_core.scenario.plots import (DIMENSIONLESS, _pyplot, _save, effort_unit, memory_unit,
                                     set_suptitle, set_title)
from ilc_core.trial import INJECTION_EFFORT, INJECTION_POSITION_REFERENCE


def loop_unit(signal: LearnedSignal, injection: Optional[str] = None,
              position_unit: str = "rad") -> str:
    """The unit of the identified loop's gain: the learned signal's (-u', an effort, or q) per
    the memory's, played as ``injection``. None: as the law learns by default, an effort memory
    for the feedback-effort loop (De Luca-Paesano-Ulivi), a position reference for the position
    loop (Kavli, reference learning)."""
    if signal is LearnedSignal.FEEDBACK_EFFORT:
        output, injection = effort_unit(position_unit), injection or INJECTION_EFFORT
    else:
        output, injection = position_unit, injection or INJECTION_POSITION_REFERENCE
    memory = memory_unit(injection, position_unit)
    return DIMENSIONLESS if memory == output else f"{output} / {memory}"


def plot_identification(result, title: str, path, injection: Optional[str] = None,
                        position_unit: str = "rad") -> pathlib.Path:
    """``injection`` (the trials' memory) and ``position_unit`` give the loop's unit
    (:func:`loop_unit`)."""
    pyplot = _pyplot()
    joints = list(result.joints.values())
    gain_unit = loop_unit(result.signal, injection, position_unit)
    # every panel keeps its own frequency axis and label: a shared one hides the upper ones'
    figure, axes = pyplot.subplots(3, len(joints), figsize=(5.5 * len(joints), 8.6),
                                   squeeze=False)
    for column, found in enumerate(joints):
        estimate = found.estimate
        shown = estimate.frequencies > 0
        frequencies = estimate.frequencies[shown]
        # H1 only where the data inform it: elsewhere it is noise over a near-zero input
        informed = estimate.informed(result.minimum_coherence)[shown]
        response = np.where(informed, estimate.response[shown], np.nan)
        spread = 3.0 * np.minimum(estimate.relative_error()[shown], 10.0)
        magnitude = np.abs(response)
        axes[0, column].fill_between(frequencies, magnitude / (1 + spread),
                                     magnitude * (1 + spread), alpha=0.25,
                                     label="H1 ± 3 standard errors")
        axes[0, column].loglog(frequencies, magnitude, linewidth=1.0,
                               label="H1 from the trial differences (where informed)")
        axes[1, column].semilogx(frequencies, np.degrees(np.angle(response)), linewidth=1.0)
        if found.model is not None:
            fitted = found.model.frequency_response(frequencies)
            axes[0, column].loglog(frequencies, np.abs(fitted), "--",
                                   label=f"ARX{found.model.orders[:2]}")
            axes[1, column].semilogx(frequencies, np.degrees(np.angle(fitted)), "--")
        axes[2, column].semilogx(frequencies, estimate.coherence[shown], linewidth=1.0)
        axes[2, column].axhline(result.minimum_coherence, color="k", linewidth=0.8, linestyle=":")
        for low, high in found.informed_bands:
            for row in range(3):
                axes[row, column].axvspan(low, high, color="g", alpha=0.06)
        set_title(axes[0, column], found.joint)
        axes[0, column].set_ylabel(f"|loop| ({gain_unit})")
        axes[1, column].set_ylabel("phase (deg)")
        axes[2, column].set_ylabel(f"coherence ({DIMENSIONLESS})")
        axes[0, column].legend(fontsize=8)
        for row in range(3):
            axes[row, column].set_xlabel("frequency (Hz)")
            axes[row, column].grid(True, which="both", alpha=0.3)
    set_suptitle(figure, f"{title}: the loop identified ({result.signal.value}); green: "
                         "informed by the data")
    return _save(figure, path)
