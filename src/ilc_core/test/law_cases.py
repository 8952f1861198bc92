"""What the update-law tests share: a trial period, a small stable plant, and builders of
trials and memories from an error and a feedforward."""

import numpy as np

from ilc_core import filters, systems
from ilc_core.trial import Memory, TrialData

PERIOD = 0.01
# a stable, strictly causal test plant (one sample delay, a pole at 0.6)
PLANT = systems.DiscreteTransferFunction([0.0, 0.3, 0.1], [1.0, -0.6], PERIOD)


def _columns(values):
    values = np.asarray(values, dtype=float)
    return values.reshape(len(values), -1)


def make_trial(error, feedforward, injection="effort", trial_index=0, names=None, **fields):
    """A TrialData whose tracking error is ``error`` (reference a ramp, position = reference -
    error)."""
    error = _columns(error)
    names = names or tuple(f"joint_{i}" for i in range(error.shape[1]))
    reference = np.tile(np.linspace(0, 1, error.shape[0])[:, None], (1, error.shape[1]))
    return TrialData(tuple(names), PERIOD, reference, reference - error, feedforward,
                     trial_index=trial_index, injection=injection, **fields)


def make_memory(values, injection="effort", names=None, trial_index=None):
    values = _columns(values)
    names = names or tuple(f"joint_{i}" for i in range(values.shape[1]))
    extra = {} if trial_index is None else {"trial_index": trial_index}
    return Memory(tuple(names), PERIOD, values, injection=injection, **extra)


def lifted_matrix(item, n_samples):
    return filters.as_filter(item).lifted_matrix(n_samples, PERIOD)
