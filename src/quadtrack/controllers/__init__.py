"""Controllers: the paper's law (:mod:`.paper`) and its building blocks."""

from .base import Controller
from .paper import Measurement, PaperController, PaperGains, PaperOptions

__all__ = ["Controller", "Measurement", "PaperController", "PaperGains", "PaperOptions"]
