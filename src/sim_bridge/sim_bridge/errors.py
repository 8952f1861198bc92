"""Errors raised by the simulator core."""


class SimulatorInputError(ValueError):
    """Input the simulator refuses; the message names the argument, joint or value."""


class UrdfNotFoundError(SimulatorInputError, FileNotFoundError):
    """A robot description that does not exist; the message names every path tried."""
