"""Update laws: one interface (the abstract ``base.UpdateLaw``; ``base.StatefulLaw`` for a law
that keeps an estimate between trials), one class per law of the founding papers,
except the three papers whose laws are one filter pair M, L (``filter_pair.FilterPairLaw``,
built by the papers' names: ``FilterPairLaw.de_luca_paesano_ulivi``, ``.kavli``,
``.reference_learning``).

``LAWS`` maps every law's name (the scenario files' ``law.type``, ``law.name``) to what builds it.
Any of them may be wrapped by ``floor_reaching.FloorReaching`` (``floor.strategy``), which
changes how it approaches the noise floor, not the law.
"""

from .arimoto import Arimoto
from .base import ContractionTerms, StatefulLaw, UpdateLaw, UpdateResult
from .filter_pair import (DE_LUCA_PAESANO_ULIVI, KAVLI_ON_POSITION_REFERENCE, REFERENCE_LEARNING,
                          FilterPairForm, FilterPairLaw, LearnedSignal)
from .floor_reaching import FloorReaching, FloorSettings, FloorStrategy
from .kavli import ar_model, inverse_ar_model, inverse_model_lowpass
from .model_inverse import InverseModel, ModelInverse
from .norm_optimal import NormOptimal, NormOptimalGain
from .norm_optimal_constrained import NormOptimalConstrained
from .norm_optimal_coupled import NormOptimalCoupled
from .oh_bien_suh import OhBienSuh

LAWS = {
    DE_LUCA_PAESANO_ULIVI.law: FilterPairLaw.de_luca_paesano_ulivi,
    KAVLI_ON_POSITION_REFERENCE.law: FilterPairLaw.kavli,
    REFERENCE_LEARNING.law: FilterPairLaw.reference_learning,
    **{law.name: law for law in (Arimoto, OhBienSuh, NormOptimal, NormOptimalConstrained,
                                 ModelInverse, NormOptimalCoupled)},
}

__all__ = ["Arimoto", "ContractionTerms", "FilterPairForm", "FilterPairLaw", "FloorReaching",
           "FloorSettings", "FloorStrategy", "InverseModel",
           "LAWS", "LearnedSignal", "ModelInverse", "NormOptimal", "NormOptimalConstrained",
           "NormOptimalCoupled",
           "NormOptimalGain", "OhBienSuh", "StatefulLaw", "UpdateLaw", "UpdateResult",
           "ar_model", "inverse_ar_model", "inverse_model_lowpass"]
