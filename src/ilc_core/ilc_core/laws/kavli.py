"""Kavli 1992's models and filters: the AR plant P(z) = z^-1/A(z^-1) (Table 1), its exact
inverse, and L = B P^-1, the learning filter of his law u_{k+1} = B[u_k] + L[e_k]
(``filter_pair.FilterPairLaw.kavli``).
"""

from __future__ import annotations

from .. import systems
from ..trial import ILCInputError

AR_ORDER = 4


def _ar_coefficients(a_coeffs):
    coefficients = systems._coefficients("a_coeffs", a_coeffs)
    if coefficients[0] == 0.0:
        raise ILCInputError("a_coeffs: a0 must be non-zero")
    return coefficients


def ar_model(a_coeffs, sample_period) -> systems.DiscreteTransferFunction:
    """P(z) = z^-1 / (a0 + a1 z^-1 + ... ), Kavli's Table 1 form (100 Hz there).

    Parameters
    ----------
    a_coeffs : array_like
        a0, a1, ...; a0 non-zero.
    sample_period : float
        s.

    Returns
    -------
    systems.DiscreteTransferFunction
        The AR plant model.
    """
    return systems.DiscreteTransferFunction([0.0, 1.0], _ar_coefficients(a_coeffs), sample_period)


def inverse_ar_model(a_coeffs, sample_period) -> systems.FIRFilter:
    """The exact inverse of P(z) = z^-1/A(z^-1): the anticausal FIR a0 z + a1 + a2 z^-1 + ...

    Parameters
    ----------
    a_coeffs : array_like
        a0, a1, ...; a0 non-zero.
    sample_period : float
        s.

    Returns
    -------
    systems.FIRFilter
        The FIR with its first tap one sample ahead (origin 1).
    """
    return systems.FIRFilter(_ar_coefficients(a_coeffs), sample_period, origin=1)


def inverse_model_lowpass(a_coeffs, lowpass: systems.FIRFilter) -> systems.FIRFilter:
    """L = B P^{-1}: the inverse AR model convolved with the (zero-phase) low pass.

    Parameters
    ----------
    a_coeffs : array_like
        The AR model's a0, a1, ...
    lowpass : systems.FIRFilter
        B; its sample period is the model's.

    Returns
    -------
    systems.FIRFilter
        Kavli's learning filter L.

    Raises
    ------
    ILCInputError
        ``lowpass`` is not a FIRFilter, or a0 is zero.
    """
    if not isinstance(lowpass, systems.FIRFilter):
        raise ILCInputError(f"lowpass must be a systems.FIRFilter, got {type(lowpass).__name__}")
    return lowpass * inverse_ar_model(a_coeffs, lowpass.sample_period)
