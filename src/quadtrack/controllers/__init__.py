"""Controllers: the paper's law (:mod:`.paper`), its building blocks, and the baselines
(geometric SE(3) :mod:`.geometric`, cascaded PID :mod:`.pid`, full-state paper law
:mod:`.fullstate`)."""

from .base import Controller
from .fullstate import FullStatePaperController
from .geometric import GeometricController, GeometricGains
from .paper import Measurement, PaperController, PaperGains, PaperOptions
from .pid import CascadedPIDController, PIDGains

#: Controllers selectable by name in scenario files ([controller] type = "...").
CONTROLLERS: dict[str, type[Controller]] = {
    "paper": PaperController,
    "geometric": GeometricController,
    "pid": CascadedPIDController,
    "paper_fullstate": FullStatePaperController,
}

__all__ = [
    "CONTROLLERS",
    "CascadedPIDController",
    "Controller",
    "FullStatePaperController",
    "GeometricController",
    "GeometricGains",
    "Measurement",
    "PIDGains",
    "PaperController",
    "PaperGains",
    "PaperOptions",
]
