"""The pictures of a run, the papers' figures for the scenario: the error along the trial at trials
1, 3, 6 and the last; RMS and max error against the trial; the memory against the feedback
(the feedforward taking over); the certificate's Nyquist and contraction plots."""

from __future__ import annotations

import contextlib
import os
import pathlib
import queue
import threading
from typing import List, Optional

from ilc_core.learning.plots import plot_reports
from ilc_core.scenario.analysis import analyze
from ilc_core.scenario.plots import (_pyplot, _save, plot_analysis, plot_memory_and_feedback,
                                     set_suptitle)
from ilc_core.trial import ILCInputError
from ilc_core.trial_bag import bag_name, read_trial_bag


PREREAD_TRIALS = (1, 3, 6)  # the trials the end's plots show, but for the last
LOWEST_PRIORITY = 19        # nice


class _Trials:
    """Each trial bag read once for all the plots (a 9 s bag takes a third of a second)."""

    def __init__(self, plan):
        self._plan, self._read = plan, {}

    def __getitem__(self, k):
        if k not in self._read:
            path = self._plan.trial_directory / bag_name(k)
            try:
                self._read[k] = read_trial_bag(path).trial if path.is_dir() else None
            except ILCInputError:
                self._read[k] = None
        return self._read[k]


def plot_error_profiles(bags: _Trials, scenario, last: int, path) -> pathlib.Path:
    shown = [k for k in sorted({1, 3, 6, last}) if 1 <= k <= last]
    trials = {k: bags[k] for k in shown}
    joints = scenario.plant.joint_names
    pyplot = _pyplot()
    figure, axes = pyplot.subplots(len(joints), 1, figsize=(10, 2.6 * len(joints)), squeeze=False)
    for row, joint in enumerate(joints):
        for k, trial in trials.items():
            if trial is not None:
                axes[row, 0].plot(trial.time, trial.error[:, row], label=f"trial {k}",
                                  linewidth=1.0)
        axes[row, 0].set_ylabel(f"{joint} error ({scenario.plant.unit})")
        axes[row, 0].set_xlabel("time in the trial (s)")
        axes[row, 0].grid(True, alpha=0.3)
        axes[row, 0].legend(fontsize=8)
    set_suptitle(figure, f"{scenario.name}: tracking error along the trial")
    return _save(figure, path)


def plot_memory_against_feedback(bags: _Trials, scenario, last: int, path) -> pathlib.Path:
    trials = {k: bags[k] for k in (1, last)}
    joints = scenario.plant.joint_names
    pyplot = _pyplot()
    figure, axes = pyplot.subplots(len(joints), 1, figsize=(10, 2.8 * len(joints)), squeeze=False)
    played = trials[last] if trials[last] is not None else trials[1]
    injection = played.injection if played is not None else scenario.plant.loop.injection
    for row, joint in enumerate(joints):
        # the feedback of trial 1 (no memory yet) and of the last, and the memory the last played
        for k, trial in trials.items():
            if k != last and trial is not None and trial.feedback_effort is not None:
                axes[row, 0].plot(trial.time, trial.feedback_effort[:, row], linewidth=1.0,
                                  color="0.55", label=f"feedback u', trial {k}")
        final = trials[last]
        memory_axes = plot_memory_and_feedback(
            axes[row, 0], scenario.plant.reference.time if final is None else final.time,
            None if final is None else final.feedforward[:, row],
            None if final is None or final.feedback_effort is None
            else final.feedback_effort[:, row],
            injection, scenario.plant.unit,
            memory_label=f"memory v played on trial {last} ({injection.replace('_', ' ')})",
            feedback_label=f"feedback u', trial {last}")
        axes[row, 0].set_ylabel(f"{joint} " + axes[row, 0].get_ylabel())
        if memory_axes is not axes[row, 0]:
            memory_axes.set_ylabel(f"{joint} " + memory_axes.get_ylabel())
        axes[row, 0].grid(True, alpha=0.3)
    set_suptitle(figure, f"{scenario.name}: the memory takes over from the feedback")
    return _save(figure, path)


class RunPlotter:
    """The run's plots. What needs no later trial is done in one background thread while the
    trials run: the certificate's plot (it needs no trial; the analysis and matplotlib's start-up
    take seconds) and the reading of the bags the end's plots show (trials 1, 3 and 6, a third
    of a second each), so that both come off the end of the run. The thread runs at the lowest
    scheduling priority (nice 19, where the system lets a thread have its own): on the 2-core
    machine the composed process keeps one core busy, and its trial must not wait for plots.
    ``finish`` joins the thread and draws the plots of the trials."""

    def __init__(self, plan, scenario):
        self._plan, self._scenario = plan, scenario
        self._bags = _Trials(plan)
        self._thread: Optional[threading.Thread] = None
        self._queue: "queue.SimpleQueue[Optional[int]]" = queue.SimpleQueue()
        self._certificate: Optional[pathlib.Path] = None
        self._failure: Optional[BaseException] = None

    def start(self) -> None:
        """Draw the certificate in the background (once; later calls do nothing)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name="ilc-run-plots")
            self._thread.start()

    def learned(self, k: int) -> None:
        """Trial ``k`` is learned (its bag is written): the certificate is drawn, and the bag
        read ahead if the end's plots show it."""
        self.start()
        if k in PREREAD_TRIALS:
            self._queue.put(k)

    def _work(self) -> None:
        with contextlib.suppress(AttributeError, OSError):  # per thread on Linux only
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), LOWEST_PRIORITY)
        try:
            # the plot draws the frequency test only: the lifted test of the whole trial would
            # cost the trials CPU for nothing drawn (minutes for norm-optimal at 22,501 samples)
            self._certificate = plot_analysis(analyze(self._scenario, lifted=False),
                                              self._plan.plot_directory / "certificate.png")
        except BaseException as failure:  # raised again by finish, in the main thread
            self._failure = failure
        while True:
            k = self._queue.get()
            if k is None:
                return
            self._bags[k]  # a bag that cannot be read is None, as at the end

    def join(self) -> None:
        """Wait for the background work (a stopped run leaves no thread behind)."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None

    def finish(self, reports) -> List[pathlib.Path]:
        if not reports:
            self.join()
            return []
        self.start()  # a run of one trial, or a resumed run with nothing left to run
        self.join()
        if self._failure is not None:
            raise self._failure
        plan, scenario = self._plan, self._scenario
        directory = plan.plot_directory
        last, bags = reports[-1].trial_index, self._bags
        return [plot_reports(reports, scenario.plant.joint_names, directory / "trials.png",
                             scenario.plant.unit),
                plot_error_profiles(bags, scenario, last, directory / "error_along_trial.png"),
                plot_memory_against_feedback(bags, scenario, last,
                                             directory / "memory_vs_feedback.png"),
                self._certificate]


def plot_run(plan, scenario, reports) -> List[pathlib.Path]:
    """Every plot of a run, drawn now (``ilc run`` draws the certificate's during the run)."""
    return RunPlotter(plan, scenario).finish(reports)
