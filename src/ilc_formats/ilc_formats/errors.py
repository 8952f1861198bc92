"""The one error type for input the project refuses (a parameter, a file, a message)."""


class ILCInputError(ValueError):
    """Input that is refused, with a message that names the problem.

    Defined here, below every package, so that the engine (``ilc_core``), the parameter
    files and the nodes raise and catch the same type; ``ilc_core.trial`` re-exports it.
    """
