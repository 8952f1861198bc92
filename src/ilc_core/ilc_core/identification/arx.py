"""ARX models by least squares, the form of Kavli's Table 1 (AR(4) servo models at 100 Hz).

    y[n] + a1 y[n-1] + ... + a_na y[n-na] = b0 u[n-d] + ... + b_(nb-1) u[n-d-nb+1] + e[n]

Several records (trials, segments) are fitted together, their regressors never crossing a record
boundary. ``select_arx_order`` picks the orders by Akaike's criterion (Ljung, System
Identification, 2nd ed., sec. 16.4), the way Kavli's fourth order is a choice and not a given.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Sequence

import numpy as np
import scipy.linalg

from .. import systems
from ..trial import ILCInputError

SAMPLES_PER_PARAMETER = 10   # fewer samples than this per coefficient is a fit of the noise


class NotExcited(ILCInputError):
    """The regressors do not determine every coefficient (too poor an input, or orders too high
    for noise-free data: a pole cancels a zero)."""


@dataclasses.dataclass(frozen=True)
class ARXModel:
    """A fitted ARX model: ``a`` = [1, a1, ..., a_na], ``b`` = [b0, ..., b_(nb-1)] from lag
    ``delay``."""

    a: np.ndarray
    b: np.ndarray
    delay: int
    sample_period: float
    residual_variance: float
    n_fitted: int                # equations (samples) in the least-squares problem

    @property
    def orders(self) -> tuple:
        return (self.a.size - 1, self.b.size, self.delay)

    @property
    def aic(self) -> float:
        """Akaike's information criterion, N log(V) + 2 d (smaller is better)."""
        parameters = self.a.size - 1 + self.b.size
        return float(self.n_fitted * np.log(max(self.residual_variance, np.finfo(float).tiny))
                     + 2 * parameters)

    def transfer_function(self) -> systems.DiscreteTransferFunction:
        return systems.DiscreteTransferFunction(np.r_[np.zeros(self.delay), self.b], self.a,
                                                self.sample_period)

    def frequency_response(self, frequencies_hz) -> np.ndarray:
        return self.transfer_function().frequency_response(frequencies_hz)


def paired_records(inputs, outputs) -> list:
    if isinstance(inputs, np.ndarray) and inputs.ndim == 1:
        inputs, outputs = [inputs], [outputs]
    if len(inputs) != len(outputs) or not len(inputs):
        raise ILCInputError(f"identification: {len(inputs)} input records for {len(outputs)} "
                            "output records")
    records = []
    for index, (u, y) in enumerate(zip(inputs, outputs)):
        u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
        if u.ndim != 1 or u.shape != y.shape:
            raise ILCInputError(f"identification: record {index}: input {u.shape} and output "
                                f"{y.shape} must be equally long 1-D series")
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
            raise ILCInputError(f"identification: record {index} contains NaN or infinite values")
        records.append((u, y))
    return records


def fit_arx(inputs, outputs, sample_period: float, na: int, nb: int, delay: int = 1) -> ARXModel:
    """Least-squares ARX(na, nb, delay) fit of ``outputs`` to ``inputs`` (one series or a list of
    them)."""
    period = systems.check_sample_period(sample_period)
    if na < 0 or nb < 1 or delay < 0:
        raise ILCInputError(f"ARX orders: need na >= 0, nb >= 1, delay >= 0, got na={na}, "
                            f"nb={nb}, delay={delay}")
    lag = max(na, delay + nb - 1)
    rows, targets = [], []
    for u, y in paired_records(inputs, outputs):
        n = u.size - lag
        if n <= 0:
            continue
        columns = [-y[lag - i:lag - i + n] for i in range(1, na + 1)]
        columns += [u[lag - delay - j:lag - delay - j + n] for j in range(nb)]
        rows.append(np.column_stack(columns))
        targets.append(y[lag:])
    parameters = na + nb
    fitted = sum(t.size for t in targets)
    if fitted < SAMPLES_PER_PARAMETER * parameters:
        raise ILCInputError(f"identification: {fitted} usable samples for {parameters} ARX "
                            f"coefficients; need at least {SAMPLES_PER_PARAMETER * parameters} (a "
                            "longer or another trial)")
    regressors, target = np.vstack(rows), np.concatenate(targets)
    if not np.any(regressors[:, na:]):
        raise ILCInputError("identification: the input never changes (no memory change between "
                            "the trials?): nothing to identify")
    theta, _, rank, _ = scipy.linalg.lstsq(regressors, target, lapack_driver="gelsy")
    if rank < parameters:
        raise NotExcited(f"identification: the input does not excite {parameters} coefficients "
                         f"(rank {rank}); use a richer excitation or lower orders")
    residual = target - regressors @ theta
    return ARXModel(np.r_[1.0, theta[:na]], theta[na:], int(delay), period,
                    float(residual @ residual / fitted), int(fitted))


def select_arx_order(inputs, outputs, sample_period: float, na_range: Sequence[int] = range(1, 9),
                     nb_range: Sequence[int] = range(1, 9), delay: int = 1) -> ARXModel:
    """The ARX model of least AIC over the given orders (all fitted on the same equations)."""
    lag = max(max(na_range), delay + max(nb_range) - 1)
    # Fit every candidate on the same samples (the first ``lag`` of each record dropped), so that
    # the criteria compare like with like.
    records = paired_records(inputs, outputs)
    best, refused = None, None
    for na, nb in itertools.product(na_range, nb_range):
        shift = lag - max(na, delay + nb - 1)
        try:
            model = fit_arx([u[shift:] for u, _ in records], [y[shift:] for _, y in records],
                            sample_period, na, nb, delay)
        except NotExcited as error:  # a lower order holds the data exactly: no criterion needed
            refused = error
            continue
        if best is None or model.aic < best.aic:
            best = model
    if best is None:
        raise refused
    return best
