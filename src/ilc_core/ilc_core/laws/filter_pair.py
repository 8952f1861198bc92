"""The filter-pair law of three founding papers: next memory = M[memory] + L[signal].

The papers differ only in which recorded signal L reads, where the memory is played, which
closed loop the certificate needs as the plant, and what they call the two filters; a
``FilterPairForm`` says that, ``FilterPairLaw`` does the update once for all of them.

* De Luca, Paesano, Ulivi 1989 (``FilterPairLaw.de_luca_paesano_ulivi``):
  v_{k+1} = alpha[u'_k] + beta[v_k] (eq. 4), u' the feedback controller's own effort on trial
  k, v_k the effort memory played on it. Converges where |beta - alpha w| < 1 (eq. 6), w the
  closed loop (eq. 16 for a PD joint, ``systems.pd_closed_loop``); beta is the low pass that
  gives up learning above the band where the model is trusted (alpha = 0.25,
  beta = 1/(1 + 0.008 s) in the paper).
* De Luca & Ulivi 1992, learning on the position reference (``FilterPairLaw.reference_learning``,
  section 3, eq. 8-11): mu_k = alpha[e_k] + beta[mu_{k-1}], the next reference is y_d + mu_k;
  converges where |beta - alpha w| < 1 (eq. 9), w from reference to (link) position.
* Kavli 1992 (``FilterPairLaw.kavli``): u_{k+1} = B[u_k] + L[e_k] (eq. 3, 12), e the position
  error. Kavli adds the learned signal to the position reference of a closed servo (his P(z)
  is the closed loop from reference to position, eq. 4), hence the default injection
  'position_reference'; it works the same on effort with P the effort-to-position loop.
  L is typically the inverse model times the low pass B (``kavli.inverse_model_lowpass``).
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from ..trial import INJECTION_EFFORT, INJECTION_POSITION_REFERENCE, TrialData
from .base import (PLANT_CLOSED_LOOP, PLANT_REFERENCE_TO_OUTPUT, ContractionTerms, PerJoint,
                   UpdateLaw, _describe_filter, apply_per_joint, check_injection,
                   per_joint_filters)

PLANT_REFERENCE_OFFSET_TO_POSITION = ("P: closed loop from the position-reference offset to "
                                      "position")
PLANT_EFFORT_TO_POSITION = "P: closed loop from feedforward effort to position"


class LearnedSignal(enum.Enum):
    """The recorded series the learning filter L reads (values: the TrialData names)."""

    FEEDBACK_EFFORT = "feedback_effort"   # u', the feedback controller's own output
    POSITION_ERROR = "error"              # reference - position

    def read(self, trial: TrialData, law: str) -> np.ndarray:
        if self is LearnedSignal.POSITION_ERROR:
            return trial.error
        return trial.require(self.value, law)


@dataclasses.dataclass(frozen=True)
class FilterPairForm:
    """What tells one paper's filter-pair law from another's."""

    # the paper's name: law.name, written into provenance and JSON output
    law: str
    signal: LearnedSignal
    injection: str              # where the memory is played
    plant: str                  # which plant model P the certificate's |M - L P| needs
    memory_filter_name: str     # the paper's names of M and L, in parameters and error messages
    learning_filter_name: str


DE_LUCA_PAESANO_ULIVI = FilterPairForm("de_luca_paesano_ulivi", LearnedSignal.FEEDBACK_EFFORT,
                                       INJECTION_EFFORT, PLANT_CLOSED_LOOP, "beta", "alpha")
REFERENCE_LEARNING = FilterPairForm("reference_learning", LearnedSignal.POSITION_ERROR,
                                    INJECTION_POSITION_REFERENCE, PLANT_REFERENCE_TO_OUTPUT,
                                    "beta", "alpha")
KAVLI_ON_POSITION_REFERENCE = FilterPairForm("kavli", LearnedSignal.POSITION_ERROR,
                                             INJECTION_POSITION_REFERENCE,
                                             PLANT_REFERENCE_OFFSET_TO_POSITION, "memory_filter",
                                             "learning_filter")
KAVLI_ON_EFFORT = dataclasses.replace(KAVLI_ON_POSITION_REFERENCE, injection=INJECTION_EFFORT,
                                      plant=PLANT_EFFORT_TO_POSITION)


class FilterPairLaw(UpdateLaw):
    """memory_{k+1} = M[memory_k] + L[signal_k], per joint, in the form one paper gives it.

    Build it with the paper's constructor: ``de_luca_paesano_ulivi(alpha, beta)``,
    ``reference_learning(alpha, beta)``, ``kavli(learning_filter, memory_filter, injection)``.

    Parameters
    ----------
    form : FilterPairForm
        Which paper's law: the signal L reads, the injection, the plant the certificate needs
        and the papers' names of the two filters.
    memory_filter : filter or mapping of str to filter
        M: one filter for all joints or joint name -> filter (anything ``filters.as_filter``
        takes: a number, a model, a ``filters.Filter``).
    learning_filter : filter or mapping of str to filter
        L, in the same forms.

    Raises
    ------
    ILCInputError
        A filter ``filters.as_filter`` refuses, or an empty mapping.
    """

    def __init__(self, form: FilterPairForm, memory_filter, learning_filter):
        self.form = form
        self.name = form.law
        self.injection = form.injection
        self.memory_filter = per_joint_filters(memory_filter, form.memory_filter_name)
        self.learning_filter = per_joint_filters(learning_filter, form.learning_filter_name)

    @classmethod
    def de_luca_paesano_ulivi(cls, alpha, beta=1.0) -> "FilterPairLaw":
        """v_{k+1} = alpha[u'_k] + beta[v_k], an effort memory learned from the feedback effort.

        Parameters
        ----------
        alpha : filter or mapping of str to filter
            The learning filter on u', the feedback controller's effort (0.25 in the paper).
        beta : filter or mapping of str to filter, optional
            The memory filter (the paper's 1/(1 + 0.008 s)); default 1.

        Returns
        -------
        FilterPairLaw
            The law named 'de_luca_paesano_ulivi', injected as effort.
        """
        return cls(DE_LUCA_PAESANO_ULIVI, beta, alpha)

    @classmethod
    def reference_learning(cls, alpha, beta=1.0) -> "FilterPairLaw":
        """mu_k = alpha[e_k] + beta[mu_{k-1}], a position-reference offset learned from the error.

        Parameters
        ----------
        alpha : filter or mapping of str to filter
            The learning filter on the position error.
        beta : filter or mapping of str to filter, optional
            The memory filter; default 1.

        Returns
        -------
        FilterPairLaw
            The law named 'reference_learning', injected on the position reference.
        """
        return cls(REFERENCE_LEARNING, beta, alpha)

    @classmethod
    def kavli(cls, learning_filter, memory_filter=1.0,
              injection: str = INJECTION_POSITION_REFERENCE
              ) -> "FilterPairLaw":
        """u_{k+1} = B[u_k] + L[e_k], played on the position reference (Kavli's servo) or effort.

        Parameters
        ----------
        learning_filter : filter or mapping of str to filter
            L, typically ``kavli.inverse_model_lowpass`` (the inverse model times B).
        memory_filter : filter or mapping of str to filter, optional
            B; default 1.
        injection : str, optional
            'position_reference' (default, Kavli's servo) or 'effort'.

        Returns
        -------
        FilterPairLaw
            The law named 'kavli'.

        Raises
        ------
        ILCInputError
            An unknown injection.
        """
        form = (KAVLI_ON_POSITION_REFERENCE
                if check_injection(injection) == INJECTION_POSITION_REFERENCE
                else KAVLI_ON_EFFORT)
        return cls(form, memory_filter, learning_filter)

    # The De Luca papers' names: alpha learns, beta remembers.
    @property
    def alpha(self) -> PerJoint:
        return self.learning_filter

    @property
    def beta(self) -> PerJoint:
        return self.memory_filter

    def parameters(self):
        return {self.form.memory_filter_name: self.memory_filter.describe(_describe_filter),
                self.form.learning_filter_name: self.learning_filter.describe(_describe_filter),
                "injection": self.injection}

    def contraction_terms(self, joint):
        return ContractionTerms(self.memory_filter.for_joint(joint),
                                self.learning_filter.for_joint(joint), self.form.signal.value,
                                self.form.plant)

    def _next_values(self, trial, memory):
        signal = self.form.signal.read(trial, self.name)
        period = trial.sample_period
        learned = apply_per_joint(self.learning_filter, signal, trial.joint_names, period)
        remembered = apply_per_joint(self.memory_filter, memory.values, trial.joint_names, period)
        return remembered + learned, {}
