"""Update laws: one interface (``base.UpdateLaw``), one class per law of the founding papers."""

from .arimoto import Arimoto
from .base import ContractionTerms, UpdateLaw, UpdateResult
from .de_luca_paesano_ulivi import DeLucaPaesanoUlivi
from .kavli import Kavli, ar_model, inverse_ar_model, inverse_model_lowpass
from .model_inverse import InverseModel, ModelInverse
from .norm_optimal import NormOptimal, NormOptimalGain
from .oh_bien_suh import OhBienSuh
from .reference_learning import ReferenceLearning

LAWS = {law.name: law for law in (DeLucaPaesanoUlivi, Kavli, ReferenceLearning, Arimoto, OhBienSuh, NormOptimal,
                                  ModelInverse)}

__all__ = ["Arimoto", "ContractionTerms", "DeLucaPaesanoUlivi", "InverseModel", "Kavli", "LAWS", "ModelInverse",
           "NormOptimal", "NormOptimalGain", "OhBienSuh", "ReferenceLearning", "UpdateLaw", "UpdateResult",
           "ar_model", "inverse_ar_model", "inverse_model_lowpass"]
