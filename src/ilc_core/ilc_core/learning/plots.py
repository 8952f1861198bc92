"""The learner's reports as a picture: the error per trial on a log scale, per joint, with the
action the learner took (a rejected trial is a gap, a hold or a rollback is marked) and, once the
learner has measured it, the noise floor it estimated after each trial (dashed, the joint's
colour): where the RMS meets that line, more trials of this law will not help."""

from __future__ import annotations

import pathlib
from typing import Sequence

from matplotlib.ticker import MaxNLocator

from ilc_core.learning.records import Action, LearningReport
from ilc_core.scenario.plots import TRIAL_AXIS, _pyplot, _save, set_suptitle, set_title

_MARKERS = {Action.HELD: ("s", "held"), Action.ROLLED_BACK: ("X", "rolled back")}


def _draw_floor(axes, learned: Sequence[LearningReport], index: int, joint: str,
                color) -> None:
    """The estimated floor of ``joint`` after each trial that has one (FloorRecord)."""
    estimated = [report for report in learned
                 if report.floor is not None and index < len(report.floor.floor_rms)]
    if estimated:
        axes.semilogy([report.trial_index for report in estimated],
                      [report.floor.floor_rms[index] for report in estimated],
                      linestyle="--", drawstyle="steps-mid", color=color, linewidth=1.2,
                      label=f"{joint} floor (estimated)")


def plot_reports(reports: Sequence[LearningReport], joints, path,
                 unit: str = "rad") -> pathlib.Path:
    pyplot = _pyplot()
    figure, (rms_axes, max_axes) = pyplot.subplots(1, 2, figsize=(11, 4.2))
    learned = [report for report in reports if report.action != Action.REJECTED]
    for axes, norm, title in ((rms_axes, "rms", "RMS tracking error"),
                              (max_axes, "max_abs", "max |error|")):
        for index, joint in enumerate(joints):
            values = [getattr(report, norm)()[joint] for report in learned]
            line, = axes.semilogy([report.trial_index for report in learned], values,
                                  marker="o", markersize=3, label=joint)
            if norm == "rms":
                _draw_floor(axes, learned, index, joint, line.get_color())
        for action, (marker, label) in _MARKERS.items():
            marked = [report for report in learned if report.action == action]
            if marked:
                axes.semilogy([report.trial_index for report in marked],
                              [max(getattr(report, norm)().values()) for report in marked],
                              linestyle="none", marker=marker, markersize=9,
                              markerfacecolor="none", color="black", label=label)
        for report in reports:
            if report.action == Action.REJECTED:
                axes.axvline(report.trial_index, color="red", alpha=0.3, linewidth=6)
        axes.set_xlabel(TRIAL_AXIS)
        axes.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
        if reports:  # half a trial either side: whole trial numbers even for one or two trials
            trials = [report.trial_index for report in reports]
            axes.set_xlim(min(trials) - 0.5, max(trials) + 0.5)
        axes.set_ylabel(f"{title} ({unit})")
        set_title(axes, title)
        axes.grid(True, which="both", alpha=0.3)
        if learned:
            axes.legend(fontsize=8)
        else:  # an empty log scale's made-up decades would say nothing: say why it is empty
            axes.tick_params(axis="y", which="both", left=False, labelleft=False)
            axes.grid(False, axis="y", which="both")
            axes.text(0.5, 0.5, "no trial learned from", transform=axes.transAxes,
                      ha="center", va="center", color="red")
    if any(report.action == Action.REJECTED for report in reports):
        set_suptitle(figure, "red: trials rejected (not learned from)", points=9)
    return _save(figure, path)
