"""The divergence guard's settings (scenario or learner parameters ``guard.*``); what it does is
in ``session``: roll back when the error grows, narrow the band, stop after too many rollbacks,
and keep every memory it serves inside the safety envelope (``envelope``).

When a trial's error grows (``GuardSettings.growth``): the error norm E_k is the RMS over every
joint and sample. A trial grows when E_k > ``growth_tolerance`` x E_best, E_best the best trial's
norm, and, once the learner has a noise floor estimate (``floor_tracking``) and
``growth_spreads`` > 0, also

    E_k > E_ref + ``growth_spreads`` x s.

s, the measured non-repeating spread, is the standard deviation of one trial's error norm that
the non-repeating part of the error causes: s = sum_j sd_j / (2 J E_floor), E_floor the floor's
norm, sd_j the standard deviation of joint j's mean-square error over a trial
(``FloorEstimate.trial_mean_square_std``), sd_j^2 = sum over Welch bins i of
(4 R_i P_i + 2 P_i^2) / nu_i: R_i and P_i the repeating and non-repeating power in bin i (the
repeating part's cross term with the noise, and the noise's own), nu_i = 2 B_i T the bin's
degrees of freedom in a trial of T s; the joints' parts are added as if fully correlated. s is the
estimate's when the best trial was learned: a divergence since then, whose trial-to-trial growth
the estimate would count as non-repeating, cannot widen it (when the best trial came before the
first estimate, the estimate before trial k).

E_ref is the larger of E_best and the floor's norm measured when the best trial was learned: the
best trial is the lowest of many noisy ones, so after 40 trials at the floor it lies about 2.2
spreads below the norm its memory gives (the expected lowest of 40 Gaussian draws); against E_best
alone a trial one spread above the floor would look like growth.

So a rise within the noise (E_k within 3 s of what the best memory gives: one trial in 740 for
Gaussian noise) is no growth, whatever ``growth_tolerance``, and a real divergence is, as soon as
it leaves the noise. Before the first estimate (``floor_tracking.SETTLE_TRIALS`` + 2 trials after
a start or a rollback) the ratio alone decides, as it did before the floor was measured.
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence, Tuple

from ilc_core.learning.envelope import EnvelopeAction, SafetyEnvelope, limit_values
from ilc_core.learning.floor_tracking import FloorRecord
from ilc_core.learning.store import BestMemory
from ilc_core.trial import INJECTION_EFFORT, ILCInputError
from ilc_formats.parameter_files import ParameterError, Parameters


@dataclasses.dataclass(frozen=True)
class GuardSettings:
    """The divergence guard (scenario or node parameters guard.*)."""

    growth_tolerance: float = 1.2     # e_k above best x this is growth
    growth_trials: int = 1            # growing trials in a row before the guard rolls back
    # and e_k above the best's by more than this many measured non-repeating spreads (0: off)
    growth_spreads: float = 3.0
    narrowing_factor: float = 0.5     # each narrowing multiplies the learning bandwidth by this
    max_narrowings: int = 12
    max_rollbacks: int = 3            # then learning stops at the best memory
    allow_may_diverge: bool = False   # apply an update whose certificate says may_diverge
    # the longest trial whose lifted test certifies each law tried
    lifted_max_samples: int = 2500
    # The safety envelope, in the memory's unit, one value for every joint or one per joint; 0 or
    # .inf: no limit. max_abs None: the scenario's controller.effort_limit for an effort memory
    # (``default_max_abs``), no limit for a position-reference one.
    max_abs: Optional[Tuple[float, ...]] = None
    max_rate: Tuple[float, ...] = (0.0,)     # unit/s
    max_change: Tuple[float, ...] = (0.0,)   # from the memory played last
    # Hold, not clip, by default: a memory outside its limits says something went wrong (a law
    # retuned too far, a bad trial), and the memory in force was checked and played. A clipped
    # memory is one no law learned and no certificate covers (the clip is a nonlinearity), and
    # serving it would let learning go on past the fault; holding keeps the last memory known to be
    # within the limits, and every report says which limit it hit until an operator acts.
    envelope_action: EnvelopeAction = EnvelopeAction.HOLD

    def __post_init__(self):
        if self.max_abs is not None:
            object.__setattr__(self, "max_abs", limit_values("max_abs", self.max_abs))
        object.__setattr__(self, "max_rate", limit_values("max_rate", self.max_rate))
        object.__setattr__(self, "max_change", limit_values("max_change", self.max_change))
        if not isinstance(self.envelope_action, EnvelopeAction):
            choices = [action.value for action in EnvelopeAction]
            if self.envelope_action not in choices:
                raise ILCInputError(f"parameter 'guard.envelope_action' is "
                                    f"{self.envelope_action!r}; expected one of {choices}")
            object.__setattr__(self, "envelope_action", EnvelopeAction(self.envelope_action))

    def growth(self, error_norm: float, best: Optional[BestMemory],
               floor: Optional[FloorRecord]) -> Tuple[bool, str]:
        """(does a trial of norm ``error_norm`` grow, why in words); ``best`` None: no best
        yet. ``floor``: the estimate before this trial."""
        if best is None or not error_norm > self.growth_tolerance * best.error_norm:
            return False, ""
        why = (f"error norm {error_norm:.4g} grew above {self.growth_tolerance:g} x "
               f"the best {best.error_norm:.4g}")
        spread = best.spread if best.spread is not None else (
            None if floor is None else floor.error_norm_spread)
        if spread is None or self.growth_spreads <= 0.0:
            return True, why
        reference = max(best.error_norm, best.floor_norm or 0.0)
        if error_norm <= reference + self.growth_spreads * spread:
            return False, ""
        return True, (f"{why} and above the best memory's {reference:.4g} by more than "
                      f"{self.growth_spreads:g} x the measured non-repeating spread "
                      f"{spread:.3g}")

    def envelope(self, joint_names: Sequence[str],
                 default_max_abs: Tuple[float, ...] = (0.0,)) -> SafetyEnvelope:
        """The envelope on ``joint_names``; ILCInputError naming the parameter when a list has
        another length than the joints."""
        return SafetyEnvelope(tuple(joint_names),
                              default_max_abs if self.max_abs is None else self.max_abs,
                              self.max_rate, self.max_change, self.envelope_action)

    @classmethod
    def from_parameters(cls, parameters: Parameters) -> "GuardSettings":
        guard = parameters.section("guard")
        defaults = cls()
        envelope_action = guard.string("envelope_action", defaults.envelope_action.value,
                                       choices=[action.value for action in EnvelopeAction])
        try:
            return cls(growth_tolerance=guard.number("growth_tolerance", defaults.growth_tolerance,
                                                     minimum=1.0),
                       growth_trials=guard.integer("growth_trials", defaults.growth_trials,
                                                   minimum=1),
                       growth_spreads=guard.number("growth_spreads", defaults.growth_spreads,
                                                   minimum=0.0),
                       narrowing_factor=guard.number("narrowing_factor", defaults.narrowing_factor,
                                                     minimum=0.01, maximum=0.99),
                       max_narrowings=guard.integer("max_narrowings", defaults.max_narrowings,
                                                    minimum=0),
                       max_rollbacks=guard.integer("max_rollbacks", defaults.max_rollbacks,
                                                   minimum=0),
                       allow_may_diverge=guard.boolean("allow_may_diverge",
                                                       defaults.allow_may_diverge),
                       lifted_max_samples=guard.integer("lifted_max_samples",
                                                        defaults.lifted_max_samples, minimum=0),
                       max_abs=guard.raw("max_abs", None),
                       max_rate=guard.raw("max_rate", defaults.max_rate),
                       max_change=guard.raw("max_change", defaults.max_change),
                       envelope_action=envelope_action)
        except ParameterError:
            raise
        except ILCInputError as error:  # an envelope limit: say where it was given
            raise ParameterError(f"{parameters.source}: {error}") from None


def default_max_abs(parameters: Parameters, n_joints: int, injection: str) -> Tuple[float, ...]:
    """guard.max_abs when it is not given: for an effort memory, the scenario's
    controller.effort_limit (more than the amplifier delivers is never worth learning; ``ilc run``
    gives the controller file's); no limit for a position-reference memory, or without an effort
    limit (the learner knows no other)."""
    controller = parameters.section("controller")
    if injection != INJECTION_EFFORT or not controller.has("effort_limit"):
        return (0.0,)
    try:
        limits = limit_values("max_abs", controller.raw("effort_limit"))  # .inf allowed: no limit
    except ILCInputError:
        limits = ()
    if len(limits) not in (1, n_joints) or not all(limits):
        raise ParameterError(f"{parameters.source}: parameter 'controller.effort_limit' must be "
                             f"one positive value, or one per joint ({n_joints}), "
                             f"got {controller.raw('effort_limit')!r}")
    return limits
