"""The noise floor of learning on a noisy arm: the error a trial keeps however long the law learns,
because part of it does not repeat from trial to trial.

* ``estimate``: the floor measured from the trials (``FloorEstimator``, ``FloorEstimate``): the
  non-repeating part from consecutive trials' differences, the repeating part from their mean,
  per joint and per frequency band, with chi-square intervals from the trial count;
* ``spectra``: the Welch densities, bands and degrees of freedom the estimate uses;
* ``predicted``: the floor a filter-pair law (alpha/beta, L/B) reaches on a loop, predicted from
  the repeating error and the non-repeating spectra (``predict_floor``, ``PredictedFloor``), with
  ``loop_response`` (the loop measured at a fixed memory) and ``converged`` (the repeating part's
  fixed point).
"""

from ilc_core.noise_floor.estimate import FloorEstimate, FloorEstimator
from ilc_core.noise_floor.predicted import PredictedFloor, predict_floor

__all__ = ["FloorEstimate", "FloorEstimator", "PredictedFloor", "predict_floor"]
