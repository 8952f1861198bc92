"""Identifying the loop a law learns through, from recorded trials (ROS-free).

* ``fit_arx`` / ``select_arx_order``: parametric ARX models by least squares (Kavli's AR(4) form);
* ``estimate_frequency_response``: the nonparametric H1 estimate with its coherence;
* ``identify_trials``: both per joint from the differences of trials that played different
  memories (``ilc identify``);
* ``identified_loop``: the ARX model with its uncertainty radius, the ``plant.identified``
  section ``ilc design`` (``ilc_core.design``) designs from;
* ``excitation``: the seeded multisine of an identification trial.
"""

from .arx import ARXModel, fit_arx, select_arx_order
from .frequency_response import FrequencyResponseEstimate, estimate_frequency_response
from .from_trials import JointIdentification, LearnedSignal, TrialsIdentification, identify_trials
from .identified_loop import IdentifiedJointLoop, IdentifiedLoop, identified_loop

__all__ = ["ARXModel", "FrequencyResponseEstimate", "IdentifiedJointLoop", "IdentifiedLoop",
           "JointIdentification", "LearnedSignal", "TrialsIdentification",
           "estimate_frequency_response", "fit_arx", "identified_loop", "identify_trials",
           "select_arx_order"]
