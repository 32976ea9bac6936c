"""Pointing corrections (SPEC sections 3-5): the nine-parameter model,
refraction, manual corrections and main drive offsets; both directions; and
fitting a model from a pointing session."""

from .corrections import Contributions, CorrectionState
from .model import PARAMETERS, PointingModel
from .refraction import Refraction

__all__ = ["PARAMETERS", "Contributions", "CorrectionState", "PointingModel", "Refraction"]
