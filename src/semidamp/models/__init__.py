"""Damper state equations."""

from semidamp.models.base import OUTPUT_UNITS, AbstractDamperModel
from semidamp.models.incompressible import IncompressibleDamper
from semidamp.models.single_state import SingleStateDamper

__all__ = ["OUTPUT_UNITS", "AbstractDamperModel", "IncompressibleDamper", "SingleStateDamper"]
