"""The Filter contract and the filters that only combine others (gain, cascade, sum).

This module sits below every concrete filter (``fir_filters``, ``iir_filters`` build on it),
so it cannot turn a plant model (a TransferFunction, an FIRFilter, ...) into a filter: that is
``filters.as_filter``, which needs the concrete filters. Filters here combine with filters and
real numbers (a number is a Gain); convert a model with ``filters.as_filter`` first.
"""

from __future__ import annotations

import numbers

import numpy as np

from .padding import check_n_samples, check_series
from .systems import check_frequencies, check_sample_period
from .trial import ILCInputError


def _as_operand(obj, combination: str) -> "Filter":
    """``obj`` as a Filter to combine: a Filter as it is, a real number as a Gain."""
    if isinstance(obj, Filter):
        return obj
    if isinstance(obj, numbers.Real) and not isinstance(obj, bool):
        return Gain(obj)
    raise ILCInputError(f"{combination}: cannot combine a {type(obj).__name__} with filters; "
                        f"make it a filter with filters.as_filter first")


class Filter:
    """Base of all off-line filters (see ``filters``' module docstring for the contract).

    A subclass implements ``_apply(series, period)`` on a 2-D (n_samples, n_channels) series
    and ``_response(freqs, period)``, and may give an exact ``_lifted`` faster than filtering
    the identity. ``a * b`` is "b, then a", ``a + b`` adds outputs; numbers act as gains.
    """

    def apply(self, series, sample_period) -> np.ndarray:
        """Filter a whole trial along time, its edges padded as the filter says.

        Parameters
        ----------
        series : array_like, shape (n_samples,) or (n_samples, n_joints)
            The recorded signal, finite.
        sample_period : float
            s.

        Returns
        -------
        numpy.ndarray
            The filtered series, the shape of ``series``.

        Raises
        ------
        ILCInputError
            A series that is not 1-D or 2-D or holds non-finite values, or a bad period.
        """
        series = check_series(series)
        period = check_sample_period(sample_period)
        flat = series[:, None] if series.ndim == 1 else series
        out = self._apply(flat, period)
        return out[:, 0] if series.ndim == 1 else out

    def frequency_response(self, freqs_hz, sample_period) -> np.ndarray:
        """The response of what ``apply`` does away from the trial's edges.

        Parameters
        ----------
        freqs_hz : array_like
            Frequencies in Hz, finite and >= 0.
        sample_period : float
            s.

        Returns
        -------
        numpy.ndarray
            Complex response per frequency.
        """
        return self._response(check_frequencies(freqs_hz), check_sample_period(sample_period))

    def lifted_matrix(self, n_samples, sample_period) -> np.ndarray:
        """The exact matrix of ``apply`` on a trial of ``n_samples``, edges included.

        Parameters
        ----------
        n_samples : int
            Trial length N.
        sample_period : float
            s.

        Returns
        -------
        numpy.ndarray, shape (N, N)
            F with ``apply(u) == F @ u`` for every series u of that length.
        """
        return self._lifted(check_n_samples(n_samples), check_sample_period(sample_period))

    def _lifted(self, n_samples, period):
        # Exact for any linear apply: the image of the identity's columns.
        return self._apply(np.eye(n_samples), period)

    def describe(self) -> dict:
        """The filter as JSON-serialisable data (its type and settings), for provenance."""
        return {"type": type(self).__name__}

    def __mul__(self, other):
        return Cascade(_as_operand(other, "filter product"), self)

    def __rmul__(self, other):
        return Cascade(self, _as_operand(other, "filter product"))

    def __add__(self, other):
        return ParallelSum(self, _as_operand(other, "filter sum"))

    __radd__ = __add__


class Gain(Filter):
    """y = value * u.

    Parameters
    ----------
    value : float
        A finite real number.
    """

    def __init__(self, value):
        if not isinstance(value, numbers.Real) or not np.isfinite(value):
            raise ILCInputError(f"gain must be a finite real number, got {value!r}")
        self.value = float(value)

    def _apply(self, series, period):
        return self.value * series

    def _response(self, freqs, period):
        return np.full(freqs.shape, self.value, dtype=complex)

    def _lifted(self, n_samples, period):
        return self.value * np.eye(n_samples)

    def describe(self):
        return {"type": "Gain", "value": self.value}


class Cascade(Filter):
    """Apply ``filters`` one after the other; responses multiply, lifted matrices too.

    Parameters
    ----------
    *filters : Filter or float
        At least one, applied first to last (a number is a Gain).
    """

    def __init__(self, *filters):
        if not filters:
            raise ILCInputError("Cascade needs at least one filter")
        self.filters = tuple(_as_operand(item, "Cascade") for item in filters)

    def _apply(self, series, period):
        for item in self.filters:
            series = item._apply(series, period)
        return series

    def _response(self, freqs, period):
        response = np.ones(freqs.shape, dtype=complex)
        for item in self.filters:
            response = response * item._response(freqs, period)
        return response

    def _lifted(self, n_samples, period):
        matrix = self.filters[0]._lifted(n_samples, period)
        for item in self.filters[1:]:
            matrix = item._lifted(n_samples, period) @ matrix
        return matrix

    def describe(self):
        return {"type": "Cascade", "filters": [item.describe() for item in self.filters]}


class ParallelSum(Filter):
    """The sum of the filters' outputs; responses and lifted matrices add.

    Parameters
    ----------
    *filters : Filter or float
        At least one (a number is a Gain).
    """

    def __init__(self, *filters):
        if not filters:
            raise ILCInputError("ParallelSum needs at least one filter")
        self.filters = tuple(_as_operand(item, "ParallelSum") for item in filters)

    def _apply(self, series, period):
        return sum(item._apply(series, period) for item in self.filters)

    def _response(self, freqs, period):
        return sum(item._response(freqs, period) for item in self.filters)

    def _lifted(self, n_samples, period):
        return sum(item._lifted(n_samples, period) for item in self.filters)

    def describe(self):
        return {"type": "ParallelSum", "filters": [item.describe() for item in self.filters]}
