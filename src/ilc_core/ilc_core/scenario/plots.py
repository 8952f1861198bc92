"""The pictures an engineer would draw: Nyquist of the contraction with the unit and
margin circles, Bode of the learning filters, the error norm per trial on a log scale.

Every plot here and in the other plotting modules (learning, identification, design, the run's
plots in ilc_bringup) reads at a glance: each axis says its unit in parentheses (a ratio or a
contraction says ``dimensionless``), and a title or summary too long for its place is wrapped
(:func:`wrapped`) instead of running off the figure."""

from __future__ import annotations

import pathlib
import textwrap

import numpy as np

from ilc_core.peak_search import PEAK_FLOOR
from ilc_core.trial import INJECTION_EFFORT, ILCInputError

DIMENSIONLESS = "dimensionless"
TRIAL_AXIS = "trial (index)"
# DejaVu Sans, matplotlib's default face, averages about 0.55 em a character (lower case)
_CHARACTER_WIDTH_EM = 0.55
_TITLE_POINTS = 12.0   # matplotlib's default axes title size ("large")


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")  # files only; never needs a display
    import matplotlib.pyplot as pyplot
    return pyplot


def check_plot_file(path, what: str = "plot file") -> pathlib.Path:
    """``path`` as a Path if a plot can be written there, else ILCInputError naming ``what`` and
    why: the suffix names a format matplotlib writes, and the directory exists or can be made."""
    from matplotlib.backend_bases import FigureCanvasBase
    path = pathlib.Path(path)
    formats = sorted(FigureCanvasBase.get_supported_filetypes())
    suffix = path.suffix[1:].lower()
    if suffix not in formats:
        problem = (f"format {suffix!r} is not supported" if suffix
                   else "no file suffix to tell the format")
        raise ILCInputError(f"{what} {path}: {problem} (one of {', '.join(formats)})")
    if path.is_dir():
        raise ILCInputError(f"{what} {path}: is a directory")
    existing = next(parent for parent in path.absolute().parents if parent.exists())
    if not existing.is_dir():
        raise ILCInputError(f"{what} {path}: {existing} is not a directory")
    return path


def _save(figure, path) -> pathlib.Path:
    path = check_plot_file(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.tight_layout()
        figure.savefig(path, dpi=110)
    except OSError as error:  # e.g. no permission: the user's path, not a bug
        raise ILCInputError(f"plot file {path}: cannot write it: "
                            f"{error.strerror or error}") from None
    finally:
        _pyplot().close(figure)
    return path


def effort_unit(position_unit: str) -> str:
    """The unit of an effort (the feedback u', an effort memory): N m on an arm whose positions are
    in rad; the model's input units otherwise (Oh's linear time-varying example has none)."""
    return "N m" if position_unit == "rad" else "input units"


def memory_unit(injection: str, position_unit: str) -> str:
    """The unit of a memory played as ``injection``: an effort, or a position-reference offset."""
    return effort_unit(position_unit) if injection == INJECTION_EFFORT else position_unit


def wrapped(text: str, width_inches: float, points: float = _TITLE_POINTS) -> str:
    """``text`` broken into lines that fit ``width_inches`` at ``points``: a title or summary that
    would otherwise run off the figure (matplotlib never breaks a line by itself)."""
    per_line = max(16, int(width_inches * 72.0 / (_CHARACTER_WIDTH_EM * points)))
    return "\n".join(textwrap.wrap(" ".join(text.split()), per_line)) or text


def set_title(axes, text: str, points: float = _TITLE_POINTS) -> None:
    """An axes title wrapped to the width of the axes' slot (an equal-aspect axes' box may be
    narrower; its title may still use the slot)."""
    width = axes.get_position(original=True).width * axes.get_figure().get_figwidth()
    axes.set_title(wrapped(text, width, points), fontsize=points)


def set_suptitle(figure, text: str, points: float = _TITLE_POINTS) -> None:
    """A figure title (or a summary line) wrapped to the figure's width, margins left."""
    figure.suptitle(wrapped(text, 0.96 * figure.get_figwidth(), points), fontsize=points)


def _circles(axes, margin):
    angle = np.linspace(0.0, 2.0 * np.pi, 361)
    axes.plot(np.cos(angle), np.sin(angle), color="black", linewidth=1.0, label="unit circle")
    axes.plot(margin * np.cos(angle), margin * np.sin(angle), color="grey", linestyle="--",
              linewidth=1.0, label=f"margin {margin:.3g}")


def _entry(analysis, joint, model_name):
    return next((entry for entry in analysis.entries
                 if entry.name == joint and entry.model == model_name), None)


def _band_edges(entry) -> list:
    """Band edges strictly inside the grid's range (a band reaching 0 Hz or Nyquist has no edge
    there)."""
    low, high = entry.freqs_hz[0], entry.freqs_hz[-1]
    return sorted({edge for band in entry.bands_above_1 + entry.bands_above_margin for edge in band
                   if low < edge < high})


def _mark_on_magnitude(axes, entry, color) -> None:
    # a contraction of 1e-13 (an exact model) still has a "maximum": rounding, not worth a mark
    peaks = [peak for peak in entry.refined_peaks
             if peak.frequency_hz > 0.0 and peak.value >= PEAK_FLOOR]
    axes.plot([peak.frequency_hz for peak in peaks], [peak.value for peak in peaks], "o",
              color=color, markersize=4, markerfacecolor="none")
    for low, high in entry.bands_above_1:
        axes.axvspan(max(low, entry.freqs_hz[1]), high, color=color, alpha=0.15, linewidth=0)
    for edge in _band_edges(entry):
        axes.axvline(edge, color=color, linestyle=":", linewidth=0.8)


def _mark_on_nyquist(axes, entry, terms, model, period, color) -> None:
    from ilc_core import certificate
    peaks = np.array([peak.frequency_hz for peak in entry.refined_peaks
                      if peak.value >= PEAK_FLOOR])
    if peaks.size:
        values = certificate.contraction_response(terms.memory_filter, terms.learning_filter,
                                                  model, peaks, period)
        axes.plot(values.real, values.imag, "o", color=color, markersize=4, markerfacecolor="none")
    edges = np.array(_band_edges(entry))
    if edges.size:
        values = certificate.contraction_response(terms.memory_filter, terms.learning_filter,
                                                  model, edges, period)
        axes.plot(values.real, values.imag, "x", color=color, markersize=5)


def _plot_singular_values(analysis, path) -> pathlib.Path:
    """The lifted MIMO test: every singular value of Q^1/2 (I - G_true K) Q^-1/2, largest
    first (below 1: that direction of the error contracts every trial)."""
    pyplot = _pyplot()
    figure, axes = pyplot.subplots(1, 1, figsize=(7, 4))
    for entry in analysis.entries:
        axes.semilogy(np.arange(1, entry.singular_values.size + 1), entry.singular_values,
                      label=f"{entry.name} [{entry.model}]: sigma_max {entry.max_contraction:.6g}")
    axes.axhline(1.0, color="black", linewidth=1.0)
    axes.set(xlabel="index, largest first", ylabel=f"singular value of I - G K ({DIMENSIONLESS})")
    set_title(axes, f"{analysis.scenario.name}: lifted MIMO test "
                    f"({analysis.verdict.replace('_', ' ')})")
    axes.legend(fontsize=8)
    return _save(figure, path)


def plot_analysis(analysis, path) -> pathlib.Path:
    """Nyquist of beta - alpha w, |beta - alpha w| against frequency, Bode of the filters."""
    from ilc_core import certificate, filters
    pyplot = _pyplot()
    scenario = analysis.scenario
    plant, law = scenario.plant, scenario.law
    if analysis.freqs_hz is None and hasattr(analysis.entries[0], "singular_values"):
        return _plot_singular_values(analysis, path)
    if analysis.freqs_hz is None:  # time-domain condition only
        figure, axes = pyplot.subplots(1, 1, figsize=(7, 4))
        for entry in analysis.entries:
            axes.plot(entry.time, entry.rho, label=f"{entry.name} [{entry.model}]")
        axes.axhline(1.0, color="black", linewidth=1.0)
        axes.set(xlabel="time in the trial (s)",
                 ylabel=f"||I - Gamma C B(t)|| ({DIMENSIONLESS})")
        set_title(axes, f"{scenario.name}: contraction along the trial "
                        f"({analysis.verdict.replace('_', ' ')})")
        axes.legend()
        return _save(figure, path)

    freqs = analysis.freqs_hz
    period = plant.sample_period
    figure, ((nyquist, magnitude), (bode, residual)) = pyplot.subplots(2, 2, figsize=(13, 10))
    _circles(nyquist, scenario.margin)
    for joint, models in plant.certificate_models.items():
        terms = law.contraction_terms(joint)
        for model_name, model in models.items():
            curve = certificate.contraction_response(terms.memory_filter, terms.learning_filter,
                                                     model, freqs, period)
            line, = nyquist.plot(curve.real, curve.imag, label=f"{joint} [{model_name}]")
            entry = _entry(analysis, joint, model_name)
            if entry is not None:
                _mark_on_nyquist(nyquist, entry, terms, model, period, line.get_color())
    nyquist.set(xlabel=f"Re(beta - alpha w) ({DIMENSIONLESS})",
                ylabel=f"Im(beta - alpha w) ({DIMENSIONLESS})")
    set_title(nyquist, "Nyquist of beta - alpha w: refined peaks (o), band edges (x)")
    nyquist.set_aspect("equal", adjustable="datalim")
    nyquist.legend(fontsize=7)

    for entry in analysis.entries:
        line, = magnitude.plot(freqs[1:], entry.contraction[1:],
                               label=f"{entry.name} [{entry.model}]")
        _mark_on_magnitude(magnitude, entry, line.get_color())
    magnitude.axhline(1.0, color="black", linewidth=1.0)
    magnitude.axhline(scenario.margin, color="grey", linestyle="--", linewidth=1.0)
    worst = max(analysis.entries, key=lambda entry: entry.max_contraction)
    # the note goes on the side of the peak with room: left of a peak in the upper decades
    leftward = worst.max_contraction_hz > np.sqrt(freqs[1] * freqs[-1])
    magnitude.annotate(f"{worst.max_contraction:.4g} at {worst.max_contraction_hz:.5g} Hz",
                       (worst.max_contraction_hz, worst.max_contraction),
                       textcoords="offset points", xytext=(-8 if leftward else 8, 8),
                       ha="right" if leftward else "left", fontsize=7)
    magnitude.set(xscale="log", xlabel="frequency (Hz)",
                  ylabel=f"|beta - alpha w| ({DIMENSIONLESS})")
    set_title(magnitude, f"contraction: {analysis.verdict.replace('_', ' ')} "
                         "(bands above 1 shaded)")
    magnitude.legend(fontsize=7)

    for joint in plant.joint_names:
        terms = law.contraction_terms(joint)
        for label, item in (("memory (beta, B)", terms.memory_filter),
                            ("learning (alpha, L)", terms.learning_filter)):
            response = filters.as_filter(item).frequency_response(freqs[1:], period)
            bode.plot(freqs[1:], 20.0 * np.log10(np.maximum(np.abs(response), 1e-12)),
                      label=f"{joint}: {label}")
    low, high = bode.get_ylim()
    # a filter's -250 dB at Nyquist would flatten the rest
    bode.set_ylim(max(low, -80.0), max(high, 5.0))
    bode.set(xscale="log", xlabel="frequency (Hz)", ylabel="gain (dB)")
    set_title(bode, "Bode magnitude of the filters")
    bode.legend(fontsize=7)

    for entry in analysis.entries:
        if entry.error_ratio is not None:
            residual.plot(freqs[1:], entry.error_ratio[1:], label=f"{entry.name} [{entry.model}]")
    residual.axhline(0.01, color="grey", linestyle=":", linewidth=1.0)
    residual.axhline(0.5, color="grey", linestyle="--", linewidth=1.0)
    residual.set(xscale="log", yscale="log", xlabel="frequency (Hz)",
                 ylabel=f"|e_inf / e_0| ({DIMENSIONLESS})")
    set_title(residual, "predicted converged error / error without learning (Kavli eq. 13)")
    residual.legend(fontsize=7)
    # the certificate's summary runs to several hundred characters: wrapped, never cut
    set_suptitle(figure, f"{scenario.name}: {analysis.summary}", points=9)
    return _save(figure, path)


def _draw_floor(axes, floor, joint: str, unit: str, color) -> None:
    """The predicted floor of ``joint`` (noise_floor.predicted) as two horizontal lines in the
    joint's colour: the law's floor, and the floor of the non-repeating part alone."""
    if floor is None:
        return
    entry = next((item for item in floor.joints if item.joint == joint), None)
    if entry is None or not np.isfinite(entry.predicted):
        return
    axes.axhline(entry.predicted, color=color, linestyle="-.", linewidth=1.2,
                 label=f"{joint} predicted floor {entry.predicted:.3g} {unit} RMS")
    axes.axhline(entry.nonrepeating_alone, color=color, linestyle=":", linewidth=1.2,
                 label=f"{joint} non-repeating alone {entry.nonrepeating_alone:.3g} {unit} RMS")


def plot_learning(run, path) -> pathlib.Path:
    """Error norm per trial (log scale), the error along the trial for a few trials, and
    how the effort moves from feedback to memory on the last trial (1989 Figs. 6-10)."""
    from matplotlib.ticker import MaxNLocator
    pyplot = _pyplot()
    scenario = run.scenario
    names = scenario.plant.joint_names
    unit = scenario.plant.unit
    trials = [summary.trial for summary in run.summaries]
    last = run.kept_trials[max(run.kept_trials)]
    has_effort = last.feedback_effort is not None
    figure, axes = pyplot.subplots(1, 3 if has_effort else 2,
                                   figsize=(16 if has_effort else 11, 4.5))
    norms = axes[0]
    for joint in names:
        line, = norms.semilogy(trials, [summary.rms[joint] for summary in run.summaries],
                               marker="o", label=f"{joint} RMS")
        norms.semilogy(trials, [summary.max_abs[joint] for summary in run.summaries], marker=".",
                       linestyle="--", label=f"{joint} max |e|")
        _draw_floor(norms, getattr(run, "floor", None), joint, unit, line.get_color())
    if scenario.tolerance:
        norms.axhline(scenario.tolerance, color="black", linewidth=1.0, label="tolerance")
    norms.set(xlabel=TRIAL_AXIS, ylabel=f"tracking error ({unit})")
    norms.xaxis.set_major_locator(MaxNLocator(integer=True))
    set_title(norms, "error per trial")
    norms.legend(fontsize=7)

    errors = axes[1]
    time = scenario.plant.reference.time
    for index, trial in sorted(run.kept_trials.items()):
        errors.plot(time, trial.error[:, 0], label=f"trial {index}")
    errors.set(xlabel="time in the trial (s)", ylabel=f"{names[0]} error ({unit})")
    set_title(errors, f"{names[0]}: error along the trial")
    errors.legend(fontsize=7)

    if has_effort:
        plot_memory_and_feedback(axes[2], time, last.feedforward[:, 0],
                                 last.feedback_effort[:, 0], last.injection, unit,
                                 memory_label=f"memory v (trial {last.trial_index})")
        set_title(axes[2], f"{names[0]}: feedback handed to the memory")
    set_suptitle(figure, f"{scenario.name}: {scenario.description}", points=9)
    return _save(figure, path)


def plot_memory_and_feedback(axes, time, memory, feedback, injection: str, position_unit: str,
                             memory_label: str, feedback_label: str = "feedback u'"):
    """The memory v against the feedback u' on ``axes``, each in its unit: one effort axis when
    the memory is an effort, else the memory (a position-reference offset) on a right-hand axis
    of its own (a rad and an N m on one scale would flatten one of them). Returns the memory's
    axes."""
    effort = effort_unit(position_unit)
    time_label = "time in the trial (s)"
    if injection == INJECTION_EFFORT:
        if memory is not None:
            axes.plot(time, memory, linewidth=1.4, label=memory_label)
        if feedback is not None:
            axes.plot(time, feedback, linewidth=1.0, label=feedback_label)
        axes.set(xlabel=time_label, ylabel=f"effort ({effort})")
        axes.legend(fontsize=7)
        return axes
    if feedback is not None:
        axes.plot(time, feedback, linewidth=1.0, color="C1", label=feedback_label)
    axes.set(xlabel=time_label, ylabel=f"feedback u' ({effort})")
    reference = axes.twinx()
    if memory is not None:
        reference.plot(time, memory, linewidth=1.4, color="C0", label=memory_label)
    reference.set_ylabel(f"memory v ({memory_unit(injection, position_unit)})")
    # one legend for both scales, every line of either, on the twin (drawn above axes' lines)
    handles, labels = (sum(pair, []) for pair in zip(axes.get_legend_handles_labels(),
                                                     reference.get_legend_handles_labels()))
    reference.legend(handles, labels, fontsize=7)
    return reference
