"""Models: the general state-space form and the dampers written on it."""

from semidamp.models.base import OUTPUT_UNITS, AbstractDamperModel, AbstractModel, KernelModel
from semidamp.models.damper import HydraulicDamper
from semidamp.models.incompressible import IncompressibleDamper
from semidamp.models.single_state import SingleStateDamper

__all__ = ["OUTPUT_UNITS", "AbstractDamperModel", "AbstractModel", "HydraulicDamper", "IncompressibleDamper",
           "KernelModel", "SingleStateDamper"]
