"""`ilc analyze`: the convergence certificate of a scenario's law on its plant models.

Linear time-invariant laws (De Luca-Paesano-Ulivi, Kavli, reference learning, model
inverse, Arimoto on an LTI plant) get the frequency test |beta - alpha w| over the
plant's model set (and Kavli's amplitude/phase window when asked) on one grid that resolves
every joint's filters and models, plus the lifted finite-trial test at the trial's full length
(matrix-free, up to ``certificate.max_lifted_samples``); laws on time-varying multivariable
plants (Oh-Bien-Suh, Arimoto on the 1988 plants) get the time-domain condition
||I - Gamma C B(t)|| < 1, and coupled norm-optimal the lifted MIMO test of the whole trial on
the true loop's linearisation.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from ilc_core import certificate, frequency_grid, laws, time_varying
from ilc_core.certificate import AmplitudePhaseWindow, Certificate
from ilc_core.laws.norm_optimal_coupled_certificate import certify_coupled
from ilc_core.models.two_link_linearised import linearise_loop
from ilc_formats.parameter_files import ParameterError

# The lifted test runs matrix-free in O(N) per product: a 10^5-sample trial (100 s at 1 kHz)
# takes seconds. Above this, or with certificate.max_lifted_samples: 0, it is skipped.
DEFAULT_MAX_LIFTED_SAMPLES = 100_000

WINDOWS = ("none", "envelope")


@dataclasses.dataclass
class TimeVaryingEntry:
    """One joint-group entry of the time-domain condition, shaped like a JointCertificate."""

    name: str
    model: str
    rho: np.ndarray
    time: np.ndarray
    verdict: str
    summary: str

    def to_dict(self, include_curves: bool = False) -> dict:
        index = int(np.argmax(self.rho))
        data = {"name": self.name, "model": self.model, "max_contraction": float(self.rho[index]),
                "max_contraction_hz": None, "max_contraction_time_s": float(self.time[index]),
                "max_contraction_tolerance_hz": None, "refined_peaks": [],
                "bands_above_1": [], "bands_above_margin": [], "lifted_spectral_radius": None,
                "lifted_max_singular_value": None, "lifted_structure": None,
                "lifted_methods": None, "verdict": self.verdict, "summary": self.summary}
        if include_curves:
            data["time_s"] = self.time.tolist()
            data["contraction"] = self.rho.tolist()
        return data


@dataclasses.dataclass
class Analysis:
    scenario: object
    entries: list
    verdict: str
    summary: str
    freqs_hz: Optional[np.ndarray] = None
    lifted_note: str = ""
    grid: Optional[frequency_grid.GridComposition] = None

    def to_dict(self, include_curves: bool = False) -> dict:
        scenario = self.scenario
        joints = []
        for entry in self.entries:
            data = entry.to_dict(include_curves)
            data.update(residual_bands(entry, self.freqs_hz))
            joints.append(data)
        return {"scenario": scenario.name, "description": scenario.description,
                "sources": list(scenario.sources), "law": scenario.law.name,
                "sample_period": scenario.plant.sample_period,
                "n_samples": scenario.plant.reference.n_samples, "margin": scenario.margin,
                "verdict": self.verdict, "summary": self.summary, "lifted_note": self.lifted_note,
                "grid": None if self.grid is None else self.grid.to_dict(), "joints": joints}


def residual_bands(entry, freqs_hz) -> dict:
    """Where the predicted converged error e_inf / e_0 (1992 eq. 10, Kavli eq. 13) is below
    1 % (learning nearly exact) and from where it is above 50 % (learning gives up)."""
    ratio = getattr(entry, "error_ratio", None)
    if ratio is None or freqs_hz is None:
        return {"residual_below_1pct_up_to_hz": None, "residual_above_half_from_hz": None}
    ratio = np.where(np.isfinite(ratio), ratio, np.inf)
    above_small = np.flatnonzero(ratio >= 0.01)
    below_up_to = None if above_small.size and above_small[0] == 0 else float(
        freqs_hz[above_small[0] - 1] if above_small.size else freqs_hz[-1])
    above_half = np.flatnonzero(ratio > 0.5)
    return {"residual_below_1pct_up_to_hz": below_up_to,
            "residual_above_half_from_hz": (float(freqs_hz[above_half[0]]) if above_half.size
                                            else None)}


def _window(scenario, freqs) -> Optional[dict]:
    identified = scenario.plant.identified
    if identified is not None:  # what the trials left uncertain is part of what they say
        return {joint: loop.window(freqs, identified.unknown_gain_factor)
                for joint, loop in identified.joints.items()}
    section = scenario.parameters.section("certificate")
    kind = section.string("window", "none", choices=WINDOWS)
    if kind == "none":
        return None
    gain_factor = section.number("window_gain_factor", 1.0, minimum=1.0)
    phase_deg = section.number("window_phase_deg", 0.0, minimum=0.0)
    return {joint: AmplitudePhaseWindow.envelope(models, freqs, scenario.plant.sample_period)
            .widened(gain_factor, phase_deg)
            for joint, models in scenario.plant.certificate_models.items()}


def scenario_grid(scenario) -> frequency_grid.FrequencyGrid:
    """One grid for every joint: it resolves each joint's filters and models, and holds the
    DFT frequencies of the scenario's trial."""
    plant = scenario.plant
    objects = []
    for joint, models in plant.certificate_models.items():
        terms = scenario.law.contraction_terms(joint)
        objects += [terms.memory_filter, terms.learning_filter] + list(models.values())
    log_points = scenario.parameters.integer("certificate.frequency_points",
                                             frequency_grid.DEFAULT_LOG_POINTS, minimum=2)
    return frequency_grid.resolving_grid(plant.sample_period, objects, plant.reference.n_samples,
                                         log_points)


def lifted_trial_length(scenario, lifted: bool = True):
    """(samples the lifted test runs for, or None; why not, or "")."""
    n_samples = scenario.plant.reference.n_samples
    limit = scenario.parameters.integer("certificate.max_lifted_samples",
                                        DEFAULT_MAX_LIFTED_SAMPLES, minimum=0)
    if not lifted:
        return None, "lifted test not asked for (analyze(..., lifted=False))"
    if limit == 0:
        return None, "lifted test off (certificate.max_lifted_samples = 0)"
    if n_samples > limit:
        return None, (f"lifted test skipped: the trial has {n_samples} samples, more than "
                      f"certificate.max_lifted_samples = {limit}")
    return n_samples, ""


def _linear(scenario, lifted: bool) -> Analysis:
    plant = scenario.plant
    grid = scenario_grid(scenario)
    lifted_samples, note = lifted_trial_length(scenario, lifted)
    result: Certificate = certificate.certify(
        scenario.law, plant.certificate_models, plant.sample_period, freqs_hz=grid.freqs_hz,
        n_samples=lifted_samples, margin=scenario.margin, windows=_window(scenario, grid.freqs_hz),
        window_interior=plant.identified is not None)
    notes = [note] + sorted({f"{entry.name} [{entry.model}]: {entry.lifted_note}"
                             for entry in result.entries if getattr(entry, "lifted_note", "")})
    return Analysis(scenario, result.entries, result.verdict, result.summary, grid.freqs_hz,
                    "; ".join(text for text in notes if text), grid.composition)


def _coupled(scenario) -> Analysis:
    """A coupled norm-optimal law: the lifted MIMO test on the true loop's linearisation along
    the reference (``laws.norm_optimal_coupled_certificate``)."""
    plant, law = scenario.plant, scenario.law
    true_loop = linearise_loop(plant.loop, plant.reference, description="linearised true loop")
    result = certify_coupled(law, true_loop, scenario.margin)
    return Analysis(scenario, result.entries, result.verdict, result.summary,
                    lifted_note="time-varying multivariable plant: the lifted MIMO test of the "
                                "whole trial, no frequency test")


def _time_varying(scenario) -> Analysis:
    plant, law = scenario.plant, scenario.law
    if isinstance(law, laws.NormOptimalCoupled):
        return _coupled(scenario)
    if plant.input_matrix is None:
        raise ParameterError(f"{scenario.parameters.source}: law {law.name!r} on this plant has "
                             "no certificate")
    m = len(plant.joint_names)
    true_b = plant.input_matrix("true")
    if isinstance(law, laws.OhBienSuh):
        initial_b = (np.broadcast_to(law.initial_B, true_b.shape) if law.initial_B.ndim == 2
                     else law.initial_B)
        gain, output, model = (time_varying.pseudo_inverse(initial_b), np.eye(2 * m),
                               "initial estimate B~_0")
    elif isinstance(law, laws.Arimoto):
        gains = [law.d_gain.for_joint(joint) for joint in plant.joint_names]
        gain = np.diag(gains)
        selected = slice(m, 2 * m) if law.output == "velocity" else slice(0, m)
        output = np.eye(2 * m)[selected]
        model = "true B(t)"
    else:
        raise ParameterError(f"{scenario.parameters.source}: law {law.name!r} needs a linear "
                             "time-invariant plant model for its certificate; this plant is "
                             "time-varying")
    rho = time_varying.input_space_contraction(gain, output, true_b)
    peak = float(rho.max())
    time = plant.reference.time
    name = "+".join(plant.joint_names)
    if peak < 1.0 - 1e-12:
        verdict = "converges"
        summary = (f"{name} [{model}]: converges: ||I - Gamma C B(t)|| <= {peak:.4g} < 1 along "
                   "the trial (lambda-norm contraction; not necessarily monotone)")
    else:
        verdict = "may_diverge"
        summary = (f"{name} [{model}]: may diverge: ||I - Gamma C B(t)|| reaches {peak:.4g} >= 1 "
                   f"at t = {time[int(np.argmax(rho))]:.3g} s: the update is not a contraction"
                   + (" (the estimator refines B~ from each trial)"
                      if isinstance(law, laws.OhBienSuh) else ""))
    entry = TimeVaryingEntry(name, model, rho, time, verdict, summary)
    return Analysis(scenario, [entry], verdict, summary,
                    lifted_note="time-varying plant: lifted test not computed")


def analyze(scenario, lifted: bool = True) -> Analysis:
    """The scenario's certificate. ``lifted`` False skips the lifted test (a caller certifying
    many laws quickly, e.g. the learner narrowing a bandwidth); so does
    ``certificate.max_lifted_samples: 0``."""
    if scenario.plant.certificate_models is not None:
        return _linear(scenario, lifted)
    return _time_varying(scenario)
