"""The picture of an identification: per joint the H1 magnitude and phase with a
three-standard-error band, the ARX fit over it, and the coherence with the threshold from which the
data inform."""

from __future__ import annotations

import pathlib

import numpy as np

from ilc_core.scenario.plots import _pyplot, _save


def plot_identification(result, title: str, path) -> pathlib.Path:
    pyplot = _pyplot()
    joints = list(result.joints.values())
    figure, axes = pyplot.subplots(3, len(joints), figsize=(5.5 * len(joints), 8), squeeze=False,
                                   sharex="col")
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
        axes[0, column].set_title(found.joint)
        axes[0, column].set_ylabel("|loop|")
        axes[1, column].set_ylabel("phase (deg)")
        axes[2, column].set_ylabel("coherence")
        axes[2, column].set_xlabel("frequency (Hz)")
        axes[0, column].legend(fontsize=8)
        for row in range(3):
            axes[row, column].grid(True, which="both", alpha=0.3)
    figure.suptitle(f"{title}: the loop identified ({result.signal.value}); green: informed by "
                    "the data")
    return _save(figure, path)
