"""Linear models in the form the papers use them: transfer functions in, frequency responses out.

Conventions follow scipy.signal:

* ``TransferFunction`` is continuous time, coefficients in descending powers of s,
  optionally times ``e^{s*lead}`` (a negative lead is a delay).
* ``DiscreteTransferFunction`` uses coefficients in powers of z^-1,
  ``z^shift * (b0 + b1 z^-1 + ...) / (a0 + a1 z^-1 + ...)``, like ``scipy.signal.freqz``.
* ``FIRFilter`` is a finite (possibly non-causal) impulse response whose tap number
  ``origin`` sits at lag 0.

Frequencies are always in Hz. Everything here is a description of a linear operator;
applying one to recorded data (with a trial's edges) is the business of ``filters``.
"""

from __future__ import annotations

import numbers

import numpy as np
import scipy.signal

# F401: systems.check_sample_period is public
from .trial import ILCInputError, check_sample_period  # noqa: F401

# Leads/delays within this fraction of a sample of a whole number of samples count as whole.
_SAMPLE_TOLERANCE = 1e-6


def check_frequencies(freqs_hz, name: str = "freqs_hz") -> np.ndarray:
    """Frequencies as a non-empty 1-D float array in Hz, finite and >= 0 (a scalar: one).

    Raises
    ------
    ILCInputError
        Anything else, naming ``name``.
    """
    freqs = np.asarray(freqs_hz, dtype=float)
    if freqs.ndim == 0:
        freqs = freqs[None]
    if freqs.ndim != 1 or freqs.size == 0:
        raise ILCInputError(f"{name}: expected a non-empty 1-D array of frequencies in Hz, got "
                            f"shape {freqs.shape}")
    if not np.all(np.isfinite(freqs)):
        raise ILCInputError(f"{name}: contains NaN or infinite frequencies")
    if np.any(freqs < 0):
        raise ILCInputError(f"{name}: frequencies must be >= 0 Hz, got {freqs.min()!r}")
    return freqs


def _coefficients(name: str, values) -> np.ndarray:
    array = np.atleast_1d(np.asarray(values, dtype=float))
    if array.ndim != 1 or array.size == 0:
        raise ILCInputError(f"{name}: expected a non-empty 1-D coefficient sequence, got shape "
                            f"{array.shape}")
    if not np.all(np.isfinite(array)):
        raise ILCInputError(f"{name}: contains NaN or infinite coefficients")
    return array


def whole_samples(seconds: float, sample_period: float, what: str = "lead") -> int:
    """``seconds`` as a whole number of samples, or ILCInputError saying it is not one."""
    samples = seconds / sample_period
    rounded = int(round(samples))
    if abs(samples - rounded) > _SAMPLE_TOLERANCE:
        raise ILCInputError(
            f"{what} of {seconds!r} s is {samples:.6g} samples at sample_period {sample_period!r} "
            f"s, not a whole number of samples")
    return rounded


class TransferFunction:
    """num(s)/den(s) * e^{s*lead}, continuous time.

    Parameters
    ----------
    num, den : array_like
        Coefficients in descending powers of s (leading zeros dropped); den not all zero.
    lead : float, optional
        s; negative is a delay. Default 0.

    Raises
    ------
    ILCInputError
        Non-finite coefficients or lead, or a zero denominator.
    """

    def __init__(self, num, den, lead: float = 0.0):
        num = np.trim_zeros(_coefficients("num", num), "f")
        den = np.trim_zeros(_coefficients("den", den), "f")
        if den.size == 0:
            raise ILCInputError("den: the denominator is identically zero")
        self.num = num if num.size else np.zeros(1)
        self.den = den
        lead = float(lead)
        if not np.isfinite(lead):
            raise ILCInputError(f"lead must be a finite number of seconds, got {lead!r}")
        self.lead = lead

    def __repr__(self):
        return (f"TransferFunction(num={self.num.tolist()}, den={self.den.tolist()}, "
                f"lead={self.lead})")

    def frequency_response(self, freqs_hz) -> np.ndarray:
        """The response at s = j 2 pi f.

        Parameters
        ----------
        freqs_hz : array_like
            Frequencies in Hz.

        Returns
        -------
        numpy.ndarray
            Complex response per frequency.
        """
        s = 2j * np.pi * check_frequencies(freqs_hz)
        return np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(s * self.lead)

    def dc_gain(self) -> float:
        """The response at s = 0 (+-inf for an integrator, NaN for 0/0)."""
        den0 = self.den[-1]
        num0 = self.num[-1]
        if den0 == 0.0:
            return float(np.sign(num0) * np.inf) if num0 != 0.0 else float("nan")
        return float(num0 / den0)

    @property
    def is_proper(self) -> bool:
        return self.num.size <= self.den.size

    def inverse(self) -> "TransferFunction":
        """den(s)/num(s) * e^{-s*lead}; ILCInputError for a zero transfer function."""
        if not np.any(self.num):
            raise ILCInputError("cannot invert a transfer function that is identically zero")
        return TransferFunction(self.den, self.num, -self.lead)

    def _coerce(self, other):
        if isinstance(other, TransferFunction):
            return other
        if isinstance(other, numbers.Real) and np.isfinite(other):
            return TransferFunction([float(other)], [1.0])
        return NotImplemented

    def __mul__(self, other):
        other = self._coerce(other)
        if other is NotImplemented:
            return NotImplemented
        return TransferFunction(np.polymul(self.num, other.num), np.polymul(self.den, other.den),
                                self.lead + other.lead)

    __rmul__ = __mul__

    def __truediv__(self, other):
        other = self._coerce(other)
        if other is NotImplemented:
            return NotImplemented
        return self * other.inverse()

    def __rtruediv__(self, other):
        other = self._coerce(other)
        if other is NotImplemented:
            return NotImplemented
        return other * self.inverse()

    def __add__(self, other):
        other = self._coerce(other)
        if other is NotImplemented:
            return NotImplemented
        if not np.any(other.num):
            return self
        if not np.any(self.num):
            return other
        if not np.isclose(self.lead, other.lead, rtol=0.0, atol=1e-12):
            # e^{s a} n1/d1 + e^{s b} n2/d2 is not a rational function times one exponential.
            raise ILCInputError(
                f"cannot add transfer functions with different leads ({self.lead} s and "
                f"{other.lead} s) into one TransferFunction; add their frequency responses "
                "instead")
        num = np.polyadd(np.polymul(self.num, other.den), np.polymul(other.num, self.den))
        return TransferFunction(num, np.polymul(self.den, other.den), self.lead)

    __radd__ = __add__

    def __neg__(self):
        return TransferFunction(-self.num, self.den, self.lead)

    def __sub__(self, other):
        other = self._coerce(other)
        if other is NotImplemented:
            return NotImplemented
        return self + (-other)

    def __rsub__(self, other):
        other = self._coerce(other)
        if other is NotImplemented:
            return NotImplemented
        return other + (-self)

    def discretize(self, sample_period, method: str = "bilinear",
                   alpha=None) -> "DiscreteTransferFunction":
        """The discrete equivalent at ``sample_period`` via scipy.signal.cont2discrete.

        The rational part is discretised with ``method`` ('bilinear', 'zoh', 'foh', 'euler',
        'backward_diff', 'gbt' with ``alpha``, 'impulse'); a lead or delay becomes a whole-sample
        shift and must be a whole number of samples (ILCInputError otherwise: a fractional delay
        has no exact rational discrete equivalent, so it is refused rather than rounded silently).

        Parameters
        ----------
        sample_period : float
            s.
        method : str, optional
            ``scipy.signal.cont2discrete``'s method; default 'bilinear'.
        alpha : float, optional
            The weight of method 'gbt'.

        Returns
        -------
        DiscreteTransferFunction

        Raises
        ------
        ILCInputError
            An improper transfer function, a fractional lead, or a method scipy refuses.
        """
        period = check_sample_period(sample_period)
        if not self.is_proper:
            raise ILCInputError(
                "cannot discretize an improper transfer function (numerator degree "
                f"{self.num.size - 1} > denominator degree {self.den.size - 1})")
        shift = whole_samples(self.lead, period, "lead")
        kwargs = {"alpha": alpha} if method == "gbt" else {}
        try:
            num_d, den_d, _ = scipy.signal.cont2discrete((self.num, self.den), period,
                                                         method=method, **kwargs)
        except ValueError as error:
            raise ILCInputError(f"discretize: {error}") from None
        num_d = np.atleast_1d(np.squeeze(num_d))
        den_d = np.atleast_1d(np.squeeze(den_d))
        # cont2discrete returns descending powers of z of equal degree; dividing both by z^n
        # turns them into ascending powers of z^-1 with the same coefficient arrays.
        length = max(num_d.size, den_d.size)
        num_d = np.concatenate([np.zeros(length - num_d.size), num_d])
        den_d = np.concatenate([np.zeros(length - den_d.size), den_d])
        return DiscreteTransferFunction(num_d, den_d, period, shift=shift)


class DiscreteTransferFunction:
    """z^shift * (b0 + b1 z^-1 + ...)/(a0 + a1 z^-1 + ...) at ``sample_period``.

    Parameters
    ----------
    num, den : array_like
        Coefficients in ascending powers of z^-1; a0 non-zero.
    sample_period : float
        s.
    shift : int, optional
        Whole samples of lead (negative: delay). Default 0.

    Raises
    ------
    ILCInputError
        Non-finite coefficients, a0 = 0, a bad period or a fractional shift.
    """

    def __init__(self, num, den, sample_period, shift: int = 0):
        self.num = _coefficients("num", num)
        self.den = _coefficients("den", den)
        if self.den[0] == 0.0:
            raise ILCInputError("den: the leading coefficient a0 must be non-zero")
        self.sample_period = check_sample_period(sample_period)
        if int(shift) != shift:
            raise ILCInputError(f"shift must be a whole number of samples, got {shift!r}")
        self.shift = int(shift)

    def __repr__(self):
        return (f"DiscreteTransferFunction(num={self.num.tolist()}, den={self.den.tolist()}, "
                f"sample_period={self.sample_period}, shift={self.shift})")

    def _check_period(self, sample_period):
        if sample_period is not None and not np.isclose(check_sample_period(sample_period),
                                                        self.sample_period, rtol=1e-9, atol=0.0):
            raise ILCInputError(
                f"model is defined at sample_period {self.sample_period} s, asked for "
                f"{sample_period} s")

    def frequency_response(self, freqs_hz, sample_period=None) -> np.ndarray:
        """The response at z = e^{j 2 pi f T}.

        Parameters
        ----------
        freqs_hz : array_like
            Frequencies in Hz.
        sample_period : float, optional
            If given, must be the model's (ILCInputError otherwise).

        Returns
        -------
        numpy.ndarray
            Complex response per frequency.
        """
        self._check_period(sample_period)
        freqs = check_frequencies(freqs_hz)
        _, response = scipy.signal.freqz(self.num, self.den, worN=freqs,
                                         fs=1.0 / self.sample_period)
        return response * np.exp(2j * np.pi * freqs * self.sample_period * self.shift)

    def dc_gain(self) -> float:
        """The response at z = 1."""
        return float(np.sum(self.num) / np.sum(self.den))

    def poles(self) -> np.ndarray:
        """Roots of the denominator in z (complex array, empty for an FIR)."""
        return np.roots(np.trim_zeros(self.den, "b")) if self.den.size > 1 else np.zeros(0)

    def zeros(self) -> np.ndarray:
        """Finite non-zero roots of the numerator in z (complex array)."""
        num = np.trim_zeros(self.num, "b")
        return np.roots(np.trim_zeros(num, "f")) if num.size > 1 else np.zeros(0)

    @property
    def is_fir(self) -> bool:
        return self.den.size == 1 or not np.any(self.den[1:])

    def impulse_response(self, n_samples: int) -> np.ndarray:
        """h[n] for n = -shift ... such that the returned array starts at lag 0 (causal part).

        Returned is the response at lags 0 .. n_samples-1 of the whole operator; for a
        positive shift the anticausal taps (lags < 0) are in ``anticausal_taps``.

        Parameters
        ----------
        n_samples : int
            Number of lags.

        Returns
        -------
        numpy.ndarray, shape (n_samples,)
        """
        n_samples = int(n_samples)
        causal = scipy.signal.lfilter(self.num, self.den,
                                      np.r_[1.0, np.zeros(n_samples + max(self.shift, 0) - 1)])
        # operator = z^shift * causal: value at lag n is causal[n + shift]
        lags = np.arange(n_samples) + self.shift
        out = np.zeros(n_samples)
        valid = lags >= 0
        out[valid] = causal[lags[valid]]
        return out

    def anticausal_taps(self) -> np.ndarray:
        """Impulse response at lags -shift .. -1 (empty unless shift > 0)."""
        if self.shift <= 0:
            return np.zeros(0)
        causal = scipy.signal.lfilter(self.num, self.den, np.r_[1.0, np.zeros(self.shift - 1)])
        return causal[: self.shift]

    def inverse(self) -> "DiscreteTransferFunction":
        """z^-shift A/B with B's leading zeros moved into the shift (b0 != 0); ILCInputError
        for a zero transfer function. Not checked for stability."""
        if not np.any(self.num):
            raise ILCInputError("cannot invert a transfer function that is identically zero")
        # Leading zeros of num are pure delays; move them into the shift so b0 != 0.
        leading = int(np.argmax(self.num != 0.0))
        return DiscreteTransferFunction(self.den, self.num[leading:], self.sample_period,
                                        shift=-(self.shift - leading))

    def to_fir(self) -> "FIRFilter":
        """The same operator as an FIRFilter; ILCInputError if the denominator is not constant."""
        if not self.is_fir:
            raise ILCInputError("to_fir: the denominator is not a constant, the impulse response "
                                "is infinite")
        return FIRFilter(self.num / self.den[0], self.sample_period, origin=self.shift)

    def __mul__(self, other):
        if isinstance(other, numbers.Real):
            return DiscreteTransferFunction(self.num * float(other), self.den, self.sample_period,
                                            self.shift)
        if isinstance(other, FIRFilter):
            other = other.to_transfer_function()
        if isinstance(other, DiscreteTransferFunction):
            self._check_period(other.sample_period)
            return DiscreteTransferFunction(np.convolve(self.num, other.num),
                                            np.convolve(self.den, other.den), self.sample_period,
                                            self.shift + other.shift)
        return NotImplemented

    __rmul__ = __mul__


class FIRFilter:
    """Finite impulse response; tap ``origin`` is at lag 0, tap i at lag i - origin.

    y[n] = sum_i taps[i] * u[n - (i - origin)], so origin = 0 is causal and a centred
    symmetric filter has origin = (len(taps) - 1) // 2 (zero phase).

    Parameters
    ----------
    taps : array_like
        The impulse response, finite.
    sample_period : float
        s.
    origin : int, optional
        Index of the tap at lag 0. Default 0.
    """

    def __init__(self, taps, sample_period, origin: int = 0):
        self.taps = _coefficients("taps", taps)
        self.sample_period = check_sample_period(sample_period)
        if int(origin) != origin:
            raise ILCInputError(f"origin must be a whole tap index, got {origin!r}")
        self.origin = int(origin)

    def __repr__(self):
        return (f"FIRFilter(taps={len(self.taps)} taps, sample_period={self.sample_period}, "
                f"origin={self.origin})")

    @property
    def lags(self) -> np.ndarray:
        return np.arange(self.taps.size) - self.origin

    def frequency_response(self, freqs_hz, sample_period=None) -> np.ndarray:
        """sum_i taps[i] e^{-j 2 pi f T lag_i}.

        Parameters
        ----------
        freqs_hz : array_like
            Frequencies in Hz.
        sample_period : float, optional
            If given, must be the filter's (ILCInputError otherwise).

        Returns
        -------
        numpy.ndarray
            Complex response per frequency.
        """
        if sample_period is not None and not np.isclose(check_sample_period(sample_period),
                                                        self.sample_period, rtol=1e-9, atol=0.0):
            raise ILCInputError(
                f"FIR filter is defined at sample_period {self.sample_period} s, asked for "
                f"{sample_period} s")
        omega_t = 2 * np.pi * check_frequencies(freqs_hz) * self.sample_period
        return np.exp(-1j * np.outer(omega_t, self.lags)) @ self.taps

    def dc_gain(self) -> float:
        return float(np.sum(self.taps))

    def to_transfer_function(self) -> DiscreteTransferFunction:
        return DiscreteTransferFunction(self.taps, [1.0], self.sample_period, shift=self.origin)

    def __mul__(self, other):
        if isinstance(other, numbers.Real):
            return FIRFilter(self.taps * float(other), self.sample_period, self.origin)
        if isinstance(other, FIRFilter):
            if not np.isclose(other.sample_period, self.sample_period, rtol=1e-9, atol=0.0):
                raise ILCInputError(
                    f"cannot convolve FIR filters at {self.sample_period} s and "
                    f"{other.sample_period} s")
            return FIRFilter(np.convolve(self.taps, other.taps), self.sample_period,
                             self.origin + other.origin)
        return NotImplemented

    __rmul__ = __mul__


def pd_closed_loop(inertia, damping, kp, kd) -> TransferFunction:
    """w(s) = (Kd s + Kp)/(J s^2 + (D + Kd) s + Kp), De Luca-Paesano-Ulivi 1989 eq. (16).

    Gains are torque gains (Nm/rad, Nm s/rad): Table 1 of that paper gives K_P, K_D in
    Amp/rad, so multiply them by the torque constant K_M first.

    Parameters
    ----------
    inertia : float
        J > 0, kg m^2.
    damping : float
        D >= 0, Nm s/rad.
    kp : float
        Kp > 0, Nm/rad.
    kd : float
        Kd >= 0, Nm s/rad.

    Returns
    -------
    TransferFunction
        The closed loop from position reference to position.
    """
    values = {"inertia": inertia, "damping": damping, "kp": kp, "kd": kd}
    for name, value in values.items():
        if not isinstance(value, numbers.Real) or not np.isfinite(value):
            raise ILCInputError(f"pd_closed_loop: {name} must be a finite number, got {value!r}")
    if inertia <= 0:
        raise ILCInputError(f"pd_closed_loop: inertia must be positive, got {inertia!r}")
    if kp <= 0 or kd < 0 or damping < 0:
        raise ILCInputError(
            f"pd_closed_loop: need kp > 0, kd >= 0, damping >= 0, got kp={kp}, kd={kd}, "
            f"damping={damping}")
    return TransferFunction([kd, kp], [inertia, damping + kd, kp])


def frequency_response(obj, freqs_hz, sample_period=None) -> np.ndarray:
    """Complex response of anything with one, on ``freqs_hz``.

    Scalars are constant gains; a 1-D array of the same length as ``freqs_hz`` is taken as an
    already evaluated response; TransferFunction, DiscreteTransferFunction, FIRFilter and the
    filter objects of ``filters`` (which need ``sample_period``) are evaluated.

    Parameters
    ----------
    obj : number, array_like, model or filters.Filter
        What to evaluate (a tuple is refused: wrap (num, den) in a model).
    freqs_hz : array_like
        Frequencies in Hz.
    sample_period : float, optional
        s; needed by filters, checked against discrete models.

    Returns
    -------
    numpy.ndarray
        Complex response per frequency.

    Raises
    ------
    ILCInputError
        An object without a response, or a response of the wrong shape or not finite.
    """
    freqs = check_frequencies(freqs_hz)
    if isinstance(obj, numbers.Number) and not isinstance(obj, bool):
        value = complex(obj)
        if not np.isfinite(value):
            raise ILCInputError(f"gain must be finite, got {obj!r}")
        return np.full(freqs.shape, value, dtype=complex)
    if isinstance(obj, tuple):
        # (num, den) is what scipy and some model helpers return; as an "evaluated response" it
        # would be silently wrong whenever there happen to be two frequencies.
        raise ILCInputError("a tuple is ambiguous here: wrap (num, den) as TransferFunction(num, "
                            "den) (continuous) or DiscreteTransferFunction(num, den, "
                            "sample_period)")
    if isinstance(obj, (np.ndarray, list)):
        response = np.asarray(obj, dtype=complex)
        if response.ndim == 0:
            return np.full(freqs.shape, complex(response))
        if response.shape != freqs.shape:
            raise ILCInputError(
                f"an evaluated frequency response must have one value per frequency: "
                f"got shape {response.shape} for {freqs.size} frequencies")
        if not np.all(np.isfinite(response)):
            raise ILCInputError("evaluated frequency response contains NaN or infinite values")
        return response
    if isinstance(obj, TransferFunction):
        return obj.frequency_response(freqs)
    if isinstance(obj, (DiscreteTransferFunction, FIRFilter)):
        return obj.frequency_response(freqs, sample_period)
    method = getattr(obj, "frequency_response", None)
    if method is None:
        raise ILCInputError(f"{type(obj).__name__} has no frequency response")
    if sample_period is None:
        raise ILCInputError(f"the frequency response of {type(obj).__name__} needs a "
                            "sample_period")
    return np.asarray(method(freqs, check_sample_period(sample_period)), dtype=complex)
