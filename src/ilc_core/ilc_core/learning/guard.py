"""The divergence guard's settings (scenario or learner parameters ``guard.*``); what it does is
in ``session``: roll back when the error grows, narrow the band, stop after too many rollbacks."""

from __future__ import annotations

import dataclasses

from ilc_formats.parameter_files import Parameters


@dataclasses.dataclass(frozen=True)
class GuardSettings:
    """The divergence guard (scenario or node parameters guard.*)."""

    growth_tolerance: float = 1.2     # e_k above best x this is growth
    growth_trials: int = 1            # growing trials in a row before the guard rolls back
    narrowing_factor: float = 0.5     # each narrowing multiplies the learning bandwidth by this
    max_narrowings: int = 12
    max_rollbacks: int = 3            # then learning stops at the best memory
    allow_may_diverge: bool = False   # apply an update whose certificate says may_diverge
    lifted_max_samples: int = 2500    # the longest trial whose lifted test certifies each law tried

    @classmethod
    def from_parameters(cls, parameters: Parameters) -> "GuardSettings":
        guard = parameters.section("guard")
        defaults = cls()
        return cls(growth_tolerance=guard.number("growth_tolerance", defaults.growth_tolerance, minimum=1.0),
                   growth_trials=guard.integer("growth_trials", defaults.growth_trials, minimum=1),
                   narrowing_factor=guard.number("narrowing_factor", defaults.narrowing_factor, minimum=0.01,
                                                 maximum=0.99),
                   max_narrowings=guard.integer("max_narrowings", defaults.max_narrowings, minimum=0),
                   max_rollbacks=guard.integer("max_rollbacks", defaults.max_rollbacks, minimum=0),
                   allow_may_diverge=guard.boolean("allow_may_diverge", defaults.allow_may_diverge),
                   lifted_max_samples=guard.integer("lifted_max_samples", defaults.lifted_max_samples, minimum=0))
