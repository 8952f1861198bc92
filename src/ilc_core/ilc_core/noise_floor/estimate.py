"""The noise floor measured from the trials themselves: what of the error repeats (and learning can
remove) and what does not (sensor noise, quantisation, a disturbance or a start pose that differs
in every trial), per joint and per frequency band, with the uncertainty the trial count allows.

How (``FloorEstimator``):

1. The first ``settle_trials`` trials after a (re)start are not used: the memory is still moving.
2. Of the last ``window`` trials after that, each consecutive pair gives
   d_k = (e_k - e_{k-1} - c_k) / sqrt 2, c_k the part of the change that the memory change between
   the two trials explains (``memory_change_effect``, when known). With the non-repeating part n_k
   independent from trial to trial and stationary, d_k has n_k's statistics: its mean square over
   the samples, averaged over the pairs, is the non-repeating mean square; its Welch density
   (``spectra``), summed over a band's bins, that band's.
3. The repeating part is the mean of the window's errors, each brought to the latest memory
   (e_j + the later c's): its mean square, less sigma^2 / m, the noise a mean of m trials keeps.
4. The 90 % interval of the non-repeating mean square is chi-square: nu = N_eff x nu_trial degrees
   of freedom, N_eff the trial pairs' worth (``spectra.effective_pairs``: consecutive differences
   share a trial), nu_trial the time-bandwidth product of one trial through the noise's own
   spectrum (``spectra.SpectralGrid.band_dof``); per band the same with the band's nu.
5. One trial's own spread: the mean square of e = r + n over a trial varies from trial to trial
   by var = sum over bins of (4 R_i P_i + 2 P_i^2) / nu_i (R, P the repeating and non-repeating
   power in bin i), the cross term of the repeating part with the noise and the noise's own.
6. A trial is at the floor when its mean square is within the floor's band, not above
   floor^2 + 1.645 s (one-sided 95 %) nor below floor^2 - 2.576 s (one-sided 99.5 %), s the
   combined spread of one trial and of the estimate, and the error has stopped falling: the
   newest two differences, e_k - e_{k-1} and e_{k-1} - e_{k-2}, no longer point the same way
   (their cosine over the trial is at most 0). Differences of independent noise correlate at
   -1/2; while the memory still learns they share its change and correlate near +1. Until then
   the window's mean is no repeating part yet (it straddles a falling error) and more trials will
   still help.

Assumes, as the predicted floor does: the non-repeating part is stationary within a trial,
Gaussian, and independent from trial to trial. A start-pose error is one random number per trial
in a fixed transient: its share of the power is right, but it has fewer degrees of freedom than
its spectrum suggests, so the interval is then too narrow for it.
"""

from __future__ import annotations

import dataclasses
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from scipy import stats

from ilc_core.noise_floor.spectra import SpectralGrid, effective_pairs
from ilc_core.trial import ILCInputError, check_joint_names, check_sample_period

LEVEL = 0.90                       # the intervals' coverage
ONE_SIDED_Z = stats.norm.ppf(LEVEL + (1.0 - LEVEL) / 2.0)   # 1.645: the at-floor test's margin
BELOW_Z = stats.norm.ppf(0.995)   # 2.576: how far below the floor a trial at it may be (step 6)
SETTLED_COSINE = 0.0               # the newest two differences' cosine at most this: settled


def _sqrt(values) -> np.ndarray:
    return np.sqrt(np.maximum(np.asarray(values, dtype=float), 0.0))


def _settled(errors: Sequence[np.ndarray]) -> np.ndarray:
    """(n_joints,) bool, step 6: the newest two trial-to-trial differences' cosine is at most
    SETTLED_COSINE (fewer than three trials: not known, so not settled)."""
    if len(errors) < 3:
        return np.zeros(errors[-1].shape[1], dtype=bool)
    newest, before = errors[-1] - errors[-2], errors[-2] - errors[-3]
    norms = np.linalg.norm(newest, axis=0) * np.linalg.norm(before, axis=0)
    cosine = np.sum(newest * before, axis=0) / np.where(norms > 0.0, norms, 1.0)
    return cosine <= SETTLED_COSINE


def chi_square_interval(mean_square: np.ndarray, dof: np.ndarray,
                        level: float = LEVEL) -> Tuple[np.ndarray, np.ndarray]:
    """The ``level`` interval of a mean square estimated with ``dof`` degrees of freedom."""
    tail = (1.0 - level) / 2.0
    low = mean_square * dof / stats.chi2.ppf(1.0 - tail, dof)
    high = mean_square * dof / stats.chi2.ppf(tail, dof)
    return low, high


@dataclasses.dataclass(frozen=True)
class FloorEstimate:
    """The floor as measured; RMS values in the error's unit, per joint unless said."""

    joint_names: Tuple[str, ...]
    trials_used: int                       # trials the estimate rests on
    nonrepeating_rms: np.ndarray           # (n_joints,) RMS of one trial's non-repeating part
    nonrepeating_rms_interval: Tuple[np.ndarray, np.ndarray]   # 90 % interval from the trial count
    repeating_rms: np.ndarray              # (n_joints,) RMS of the repeating part (the mean)
    floor_rms: np.ndarray                  # (n_joints,) sqrt(repeating^2 + nonrepeating^2)
    bands_hz: Tuple[Tuple[float, float], ...]
    nonrepeating_band_rms: np.ndarray      # (n_bands, n_joints)
    # beyond the shared API: the intervals of the other parts, and one trial's own spread
    repeating_rms_interval: Optional[Tuple[np.ndarray, np.ndarray]] = None   # 90 %, normal approx.
    nonrepeating_band_rms_interval: Optional[Tuple[np.ndarray, np.ndarray]] = None  # 90 % chi2
    nonrepeating_dof: Optional[np.ndarray] = None   # (n_joints,) the estimate's degrees of freedom
    # (n_joints,) standard deviation of one trial's mean-square error (unit^2) from the
    # non-repeating part, at the floor
    trial_mean_square_std: Optional[np.ndarray] = None
    # (n_joints,) the largest RMS a trial at the floor has (one-sided 95 %): see at_floor
    at_floor_rms: Optional[np.ndarray] = None
    # the smallest RMS a trial at the floor has (step 6); below it the error is still falling
    below_floor_rms: Optional[np.ndarray] = None
    # (n_joints,) bool: the newest differences no longer point the same way (step 6)
    settled: Optional[np.ndarray] = None

    def at_floor(self, rms) -> np.ndarray:
        """(n_joints,) bool: the trial is at the floor (step 6): its RMS within the floor's band,
        rms^2 <= floor^2 + 1.645 sqrt(s_trial^2 + s_floor^2) (not above the floor by more than one
        trial's own spread, ``trial_mean_square_std``, and the estimate's combined allow, one sided
        at 95 %) and not below floor^2 - 2.576 of the same, and the error settled (``settled``)."""
        values = np.asarray(rms, dtype=float)
        if values.shape != (len(self.joint_names),) or not np.all(np.isfinite(values)):
            raise ILCInputError(f"at_floor needs one finite RMS per joint "
                                f"({len(self.joint_names)}: {list(self.joint_names)}), got "
                                f"{np.asarray(rms).tolist()!r}")
        limit = self.floor_rms if self.at_floor_rms is None else self.at_floor_rms
        low = np.zeros_like(values) if self.below_floor_rms is None else self.below_floor_rms
        settled = np.ones(values.shape, bool) if self.settled is None else self.settled
        return (values <= limit) & (values >= low) & settled

    def within_band(self, rms) -> np.ndarray:
        """(n_joints,) bool: only not above the floor's band (step 6's upper bound), for a caller
        that tells a falling error from a settled one itself (``laws.floor_reaching``: from the
        law's proposed changes)."""
        values = np.asarray(rms, dtype=float)
        if values.shape != (len(self.joint_names),) or not np.all(np.isfinite(values)):
            raise ILCInputError(f"rms must be {len(self.joint_names)} finite values, got {rms!r}")
        return values <= (self.floor_rms if self.at_floor_rms is None else self.at_floor_rms)

    def error_norm_spread(self) -> float:
        """The standard deviation of a trial's error norm (the guard's: RMS over joints and
        samples, E = sqrt(mean_j ms_j)) that the non-repeating part causes, at the floor:
        sum_j s_j / (2 J E_floor), s_j the std of joint j's mean square (the joints' parts added
        as if fully correlated: the disturbance couples them through the arm)."""
        if self.trial_mean_square_std is None:
            return 0.0
        floor_norm = float(np.sqrt(np.mean(np.square(self.floor_rms))))
        if floor_norm <= 0.0:
            return 0.0
        return float(np.sum(self.trial_mean_square_std)
                     / (2.0 * len(self.joint_names) * floor_norm))

    def to_dict(self) -> dict:
        """JSON-ready (lists), the key names of the fields."""
        def listed(value):
            if value is None:
                return None
            if isinstance(value, tuple) and len(value) == 2 and isinstance(value[0], np.ndarray):
                return [value[0].tolist(), value[1].tolist()]
            return np.asarray(value).tolist()
        out = {"joint_names": list(self.joint_names), "trials_used": int(self.trials_used),
               "bands_hz": [list(band) for band in self.bands_hz]}
        for field in dataclasses.fields(self):
            if field.name not in out:
                out[field.name] = listed(getattr(self, field.name))
        out["error_norm_spread"] = self.error_norm_spread()
        return out


class FloorEstimator:
    """Incremental: ``add_trial`` each trial's error in order, ``estimate`` whenever; its state
    round-trips through arrays (``state``/``load_state``) for the learner's crash-safe store.

    ``bands_hz``: the bands to report, default octaves down from Nyquist (``spectra``)."""

    def __init__(self, joint_names: Sequence[str], sample_period: float, settle_trials: int = 3,
                 window: int = 10, bands_hz: Optional[Sequence[Sequence[float]]] = None):
        self.joint_names = check_joint_names(joint_names)
        self.sample_period = check_sample_period(sample_period)
        if int(settle_trials) != settle_trials or settle_trials < 0:
            raise ILCInputError(f"settle_trials must be an integer >= 0, got {settle_trials!r}")
        if int(window) != window or window < 2:
            raise ILCInputError(f"window must be an integer >= 2 (one trial pair), got {window!r}")
        self.settle_trials, self.window = int(settle_trials), int(window)
        self._bands = () if bands_hz is None else tuple(tuple(band) for band in bands_hz)
        for band in self._bands:
            if len(band) != 2 or not 0.0 <= band[0] < band[1]:
                raise ILCInputError(f"a noise floor band must be [low, high] Hz with "
                                    f"0 <= low < high, got {list(band)!r}")
        self.reset()

    def reset(self) -> None:
        """Forget every trial: the next ``settle_trials`` settle again."""
        self._trials_seen = 0
        self._grid: Optional[SpectralGrid] = None
        self._adjusted: List[np.ndarray] = []     # the window's errors, at the latest memory
        self._pair_density: List[np.ndarray] = []   # (n_freq, n_joints) per pair
        self._pair_mean_square: List[np.ndarray] = []   # (n_joints,) per pair

    @property
    def trials_seen(self) -> int:
        return self._trials_seen

    # ----------------------------------------------------------------- input
    def _series(self, name: str, values) -> np.ndarray:
        try:
            array = np.array(values, dtype=float)
        except (TypeError, ValueError):
            raise ILCInputError(f"{name} must be numbers (n_samples, n_joints)") from None
        n_joints = len(self.joint_names)
        if array.ndim != 2 or array.shape[1] != n_joints:
            raise ILCInputError(f"{name} must have shape (n_samples, {n_joints}) for joints "
                                f"{list(self.joint_names)}, got {array.shape}")
        if not np.all(np.isfinite(array)):
            bad = np.argwhere(~np.isfinite(array))[0]
            raise ILCInputError(f"{name} is not finite at sample {bad[0]}, joint "
                                f"{self.joint_names[bad[1]]}")
        if self._grid is not None and array.shape[0] != self._grid.n_samples:
            raise ILCInputError(f"{name} has {array.shape[0]} samples, the trials before had "
                                f"{self._grid.n_samples}")
        return array

    def add_trial(self, error, memory_change_effect=None) -> None:
        """One trial's error (n_samples, n_joints), in order. ``memory_change_effect``: the part
        of (e_k - e_{k-1}) that the memory change between the trials explains, removed first."""
        error = self._series("error", error)
        effect = (None if memory_change_effect is None
                  else self._series("memory_change_effect", memory_change_effect))
        if effect is not None and effect.shape != error.shape:
            raise ILCInputError(f"memory_change_effect has {effect.shape[0]} samples, the error "
                                f"{error.shape[0]}")
        self._trials_seen += 1
        if self._trials_seen <= self.settle_trials:
            return
        if self._grid is None:
            self._grid = SpectralGrid.build(self.sample_period, error.shape[0], self._bands)
        if self._adjusted:
            change = error - self._adjusted[-1] - (0.0 if effect is None else effect)
            difference = change / np.sqrt(2.0)
            self._pair_density.append(self._grid.density(difference))
            self._pair_mean_square.append(np.mean(np.square(difference), axis=0))
            if effect is not None:  # the earlier trials, as they would be with this memory
                self._adjusted = [past + effect for past in self._adjusted]
        self._adjusted.append(error)
        del self._adjusted[:-self.window]
        del self._pair_density[:-(self.window - 1)]
        del self._pair_mean_square[:-(self.window - 1)]

    # ----------------------------------------------------------------- the estimate
    def estimate(self) -> Optional[FloorEstimate]:
        """The floor from the window's trials; None until a trial pair after settling."""
        if not self._pair_density:
            return None
        grid, adjusted = self._grid, self._adjusted
        m = len(adjusted)
        densities, pair_mean_squares = self._pair_density, self._pair_mean_square
        pairs = len(densities)
        nonrep_power = np.mean(densities, axis=0) * grid.bin_width   # (n_freq, J)
        nonrep_ms = np.mean(pair_mean_squares, axis=0)
        trial_dof = grid.band_dof(nonrep_power)                      # (n_bands + 1, J)
        dof = effective_pairs(pairs) * trial_dof
        low, high = chi_square_interval(nonrep_ms, dof[-1])
        band_ms = grid.band_sums(nonrep_power)
        band_low, band_high = chi_square_interval(band_ms, dof[:-1])
        mean = np.mean(adjusted, axis=0)
        repeating_ms = np.maximum(np.mean(np.square(mean), axis=0) - nonrep_ms / m, 0.0)
        mean_power = grid.density(mean) * grid.bin_width
        repeating_power = np.maximum(mean_power - nonrep_power / m, 0.0)
        bin_dof = grid.bin_dof[:, None]
        trial_var = np.sum((4.0 * repeating_power * nonrep_power
                            + 2.0 * np.square(nonrep_power)) / bin_dof, axis=0)
        nonrep_var = 2.0 * np.square(nonrep_ms) / dof[-1]
        repeating_var = (np.sum((4.0 * repeating_power * nonrep_power / m
                                 + 2.0 * np.square(nonrep_power / m)) / bin_dof, axis=0)
                         + nonrep_var / m ** 2)
        repeating_half = ONE_SIDED_Z * np.sqrt(repeating_var)
        floor_ms = repeating_ms + nonrep_ms
        combined = np.sqrt(trial_var + repeating_var + nonrep_var)
        at_floor_ms = floor_ms + ONE_SIDED_Z * combined
        below_floor_ms = floor_ms - BELOW_Z * combined
        return FloorEstimate(
            joint_names=self.joint_names, trials_used=m, nonrepeating_rms=_sqrt(nonrep_ms),
            nonrepeating_rms_interval=(_sqrt(low), _sqrt(high)),
            repeating_rms=_sqrt(repeating_ms), floor_rms=_sqrt(floor_ms),
            bands_hz=grid.bands_hz, nonrepeating_band_rms=_sqrt(band_ms),
            repeating_rms_interval=(_sqrt(repeating_ms - repeating_half),
                                    _sqrt(repeating_ms + repeating_half)),
            nonrepeating_band_rms_interval=(_sqrt(band_low), _sqrt(band_high)),
            nonrepeating_dof=dof[-1], trial_mean_square_std=np.sqrt(trial_var),
            at_floor_rms=_sqrt(at_floor_ms), below_floor_rms=_sqrt(below_floor_ms),
            settled=_settled(adjusted))

    # ----------------------------------------------------------------- state
    def state(self) -> Dict[str, np.ndarray]:
        """Everything the estimator holds, as arrays (an ``np.savez`` round-trips it)."""
        n_joints = len(self.joint_names)
        n_samples = 0 if self._grid is None else self._grid.n_samples
        n_freq = 0 if self._grid is None else self._grid.frequencies.size
        return {"joint_names": np.array(self.joint_names, dtype=str),
                "sample_period": np.array(self.sample_period),
                "trials_seen": np.array(self._trials_seen, dtype=np.int64),
                "adjusted_errors": (np.array(self._adjusted) if self._adjusted
                                    else np.zeros((0, n_samples, n_joints))),
                "pair_density": (np.array(self._pair_density) if self._pair_density
                                 else np.zeros((0, n_freq, n_joints))),
                "pair_mean_square": (np.array(self._pair_mean_square) if self._pair_mean_square
                                     else np.zeros((0, n_joints)))}

    def load_state(self, arrays: Mapping[str, np.ndarray]) -> None:
        """The state ``state()`` gave (of an estimator of the same joints and sample period); a
        smaller ``window`` keeps the latest trials. ILCInputError, nothing changed, if it does
        not fit."""
        keys = ("joint_names", "sample_period", "trials_seen", "adjusted_errors", "pair_density",
                "pair_mean_square")
        missing = [key for key in keys if key not in arrays]
        if missing:
            raise ILCInputError(f"noise floor state lacks {missing}")
        names = tuple(str(name) for name in np.asarray(arrays["joint_names"]).ravel())
        if names != self.joint_names:
            raise ILCInputError(f"noise floor state is of joints {list(names)}, not "
                                f"{list(self.joint_names)}")
        period = float(np.asarray(arrays["sample_period"]))
        if not np.isclose(period, self.sample_period, rtol=1e-9, atol=0.0):
            raise ILCInputError(f"noise floor state has sample period {period} s, not "
                                f"{self.sample_period} s")
        adjusted = np.asarray(arrays["adjusted_errors"], dtype=float)
        density = np.asarray(arrays["pair_density"], dtype=float)
        mean_square = np.asarray(arrays["pair_mean_square"], dtype=float)
        seen = int(np.asarray(arrays["trials_seen"]))
        n_joints = len(self.joint_names)
        grid = (SpectralGrid.build(self.sample_period, adjusted.shape[1], self._bands)
                if adjusted.ndim == 3 and adjusted.shape[0] else None)
        consistent = (adjusted.ndim == 3 and adjusted.shape[2] == n_joints
                      and density.ndim == 3 and mean_square.shape == (density.shape[0], n_joints)
                      and density.shape[0] == max(adjusted.shape[0] - 1, 0)
                      and (grid is None or density.shape[1:] == (grid.frequencies.size,
                                                                 n_joints))
                      and seen >= adjusted.shape[0]
                      and all(np.all(np.isfinite(a)) for a in (adjusted, density, mean_square)))
        if not consistent:
            raise ILCInputError(f"noise floor state is inconsistent: errors {adjusted.shape}, "
                                f"pair densities {density.shape}, pair mean squares "
                                f"{mean_square.shape}, {seen} trials seen")
        self._trials_seen, self._grid = seen, grid
        self._adjusted = list(adjusted[-self.window:])
        self._pair_density = list(density[len(density) - len(self._adjusted) + 1:]
                                  if self._adjusted else [])
        self._pair_mean_square = list(mean_square[len(mean_square) - len(self._adjusted) + 1:]
                                      if self._adjusted else [])
