"""Controllers: the paper's law (:mod:`.paper`) and its building blocks."""

from .base import Controller
from .paper import Measurement, PaperController, PaperGains, PaperOptions

#: Controllers selectable by name in scenario files ([controller] type = "...").
CONTROLLERS: dict[str, type[Controller]] = {"paper": PaperController}

__all__ = ["CONTROLLERS", "Controller", "Measurement", "PaperController", "PaperGains",
           "PaperOptions"]
