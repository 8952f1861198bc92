"""The picture of a design, per joint: the contraction B - L w on the model inside the unit circle
and the margin's; the nominal and worst contraction against frequency, with the band the data do
not inform; the error predicted after each of the first trials and when converged, over the
first trial's error spectrum."""

from __future__ import annotations

import pathlib

import numpy as np

from ilc_core.scenario.plots import DIMENSIONLESS, _pyplot, _save, set_suptitle, set_title


def plot_design(curves: dict, designs: dict, margin: float, title: str, path) -> pathlib.Path:
    pyplot = _pyplot()
    joints = list(curves)
    figure, axes = pyplot.subplots(3, len(joints), figsize=(5.5 * len(joints), 13), squeeze=False)
    circle = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 361))
    for column, joint in enumerate(joints):
        found, design = curves[joint], designs[joint]
        polar, frequency, error = axes[0, column], axes[1, column], axes[2, column]
        polar.plot(circle.real, circle.imag, "k", linewidth=0.8, label="|B - L w| = 1")
        polar.plot(margin * circle.real, margin * circle.imag, "k:", linewidth=0.8,
                   label=f"margin {margin:.3g}")
        polar.plot(found.contraction.real, found.contraction.imag, linewidth=1.2,
                   label="B - L w, the model")
        # the identified window's reach at a few informed frequencies: discs of radius B |c| r'
        reach = found.worst - np.abs(found.contraction)
        for index in np.flatnonzero(found.known)[
                :: max(1, int(np.count_nonzero(found.known) / 8))]:
            centre, radius = found.contraction[index], reach[index]
            polar.plot(centre.real + radius * circle.real, centre.imag + radius * circle.imag,
                       color="C1", linewidth=0.6, alpha=0.7)
        polar.plot([], [], color="C1", linewidth=0.6, label="reach of the identified window")
        polar.set_aspect("equal")
        polar.set(xlabel=f"Re(B - L w) ({DIMENSIONLESS})",
                  ylabel=f"Im(B - L w) ({DIMENSIONLESS})")
        set_title(polar, f"{joint}: {design.form.value}, gain {design.gain:.3g}"
                  + (f", lead {design.lead * 1e3:.3g} ms" if design.lead else "")
                  + f", B at {design.cutoff_hz:.3g} Hz")
        polar.legend(fontsize=8, loc="lower left")
        frequency.semilogx(found.freqs_hz, np.abs(found.contraction), label="|B - L w|, the model")
        frequency.semilogx(found.freqs_hz, found.worst, "--",
                           label="worst over the identified window")
        frequency.semilogx(found.freqs_hz, found.memory, ":", label="B")
        frequency.axhline(margin, color="k", linewidth=0.8, linestyle=":")
        frequency.fill_between(found.freqs_hz, 0, 1.05, where=~found.known, color="r", alpha=0.08,
                               label="not informed by the data")
        frequency.set_ylim(0, 1.05)
        frequency.set_xlabel("frequency (Hz)")
        frequency.set_ylabel(f"contraction per trial ({DIMENSIONLESS})")
        frequency.legend(fontsize=8)
        for k, left in enumerate(found.left, start=1):
            error.loglog(found.freqs_hz, np.maximum(left, 1e-6), linewidth=0.9,
                         label=f"after {k} trial(s)")
        error.loglog(found.freqs_hz, np.maximum(found.converged, 1e-6), "k--", linewidth=1.0,
                     label="converged")
        weight = found.weight / np.gradient(found.freqs_hz)
        error.loglog(found.freqs_hz, np.maximum(weight / weight.max(), 1e-6), color="0.6",
                     linewidth=0.8, label="trial 1 error spectrum (scaled)")
        error.axhline(0.01, color="k", linewidth=0.8, linestyle=":")
        error.set_ylim(1e-5, 2)
        error.set_xlabel("frequency (Hz)")
        error.set_ylabel(f"predicted error / trial 1's ({DIMENSIONLESS})")
        error.legend(fontsize=7)
        for axis in (frequency, error):
            axis.grid(True, which="both", alpha=0.3)
    set_suptitle(figure, f"{title}: the design, within the margin over the identified window")
    return _save(figure, path)
