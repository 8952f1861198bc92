"""ilc_learner: the learner node. It turns each trial's bag into the next trial's memory
with the engine of ``ilc_core``, and serves it to the controller."""

__version__ = "0.1.0"
