"""Shared by the plot tests (ilc_core's and ilc_bringup's): whether a saved figure reads at a
glance, checked through matplotlib's public API on the figure as it is written to PNG.

``watch_saved_figures(monkeypatch)`` wraps ``Figure.savefig`` (every plot of ours ends in it, in
scenario.plots._save) so that each figure is checked right after it is written, before it is
closed: {path written: [problems]}."""

from __future__ import annotations

import itertools
import pathlib
import re

from matplotlib.figure import Figure

# a unit at the end of the label, in parentheses or brackets: "error (rad)", "gain (dB)"
UNIT = re.compile(r"[(\[][^()\[\]]+[)\]]\s*$")
TOLERANCE_PX = 1.0


def _shown(text) -> bool:
    return text.get_visible() and bool(text.get_text().strip())


def _texts(figure):
    """(what, Text) of every text we put on the figure: its texts (the suptitle among them), each
    axes' title, axis labels, annotations and legend entries."""
    found = [("figure text", text) for text in figure.texts]
    for index, axes in enumerate(figure.axes):
        name = f"axes {index} ({axes.get_title()!r})"
        found.append((f"{name} title", axes.title))
        # a twin's hidden axis draws nothing, its label neither
        found += [(f"{name} {letter} label", axis.label)
                  for letter, axis in (("x", axes.xaxis), ("y", axes.yaxis)) if axis.get_visible()]
        found += [(f"{name} text", text) for text in axes.texts]
        legend = axes.get_legend()
        if legend is not None:
            found += [(f"{name} legend", text) for text in legend.get_texts()]
    return [(what, text) for what, text in found if _shown(text)]


def legibility_problems(figure) -> list:
    """What keeps ``figure`` from reading at a glance, in words (empty: nothing)."""
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    page = figure.bbox
    problems = []
    for what, text in _texts(figure):
        box = text.get_window_extent(renderer)
        if (box.x0 < page.x0 - TOLERANCE_PX or box.x1 > page.x1 + TOLERANCE_PX
                or box.y0 < page.y0 - TOLERANCE_PX or box.y1 > page.y1 + TOLERANCE_PX):
            problems.append(f"{what} {text.get_text()!r} runs off the figure: {box.bounds} "
                            f"outside {page.bounds}")
    titles = [(what, text.get_window_extent(renderer)) for what, text in _texts(figure)
              if what == "figure text" or what.endswith(" title")]
    for (first, a), (second, b) in itertools.combinations(titles, 2):
        if a.overlaps(b):
            problems.append(f"{first} and {second} lie over each other")
    for index, axes in enumerate(figure.axes):
        for name, axis in (("x", axes.xaxis), ("y", axes.yaxis)):
            if not axis.get_visible():  # a twin's hidden axis: the one it shares is labelled
                continue
            label = axis.get_label_text()
            if not UNIT.search(label):
                problems.append(f"axes {index} ({axes.get_title()!r}): {name} label {label!r} "
                                "names no unit in parentheses or brackets")
    return problems


def watch_saved_figures(monkeypatch) -> dict:
    """{path: problems} of every figure saved from now on (until monkeypatch undoes it)."""
    checked = {}
    savefig = Figure.savefig

    def checking_savefig(figure, path, *arguments, **options):
        savefig(figure, path, *arguments, **options)
        checked[pathlib.Path(path)] = legibility_problems(figure)

    monkeypatch.setattr(Figure, "savefig", checking_savefig)
    return checked
