"""Non-dimensional units: SI at the boundary only.

Length ``L``, torque ``M_s`` (``|M|``; in rotation mode ``mu |omega| L^3``),
viscosity ``mu``; hence time ``mu L^3 / M_s``, speed ``M_s / (mu L^2)``
(``U_hat``), force ``M_s / L`` and bending stiffness ``M_s L`` (so that the
non-dimensional ``EI`` is ``1/P``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .params import Swimmer

__all__ = ["Scales"]


@dataclass(frozen=True)
class Scales:
    length: float
    torque: float
    viscosity: float

    @classmethod
    def of(cls, swimmer: Swimmer) -> "Scales":
        return cls(swimmer.L, swimmer.drive, swimmer.viscosity)

    @property
    def time(self) -> float:
        return self.viscosity * self.length**3 / self.torque

    @property
    def speed(self) -> float:
        return self.length / self.time

    @property
    def rate(self) -> float:
        return 1.0 / self.time

    @property
    def force(self) -> float:
        return self.torque / self.length

    def stiffness(self, EI_SI: float) -> float:
        """Non-dimensional bending or twist stiffness."""
        return EI_SI / (self.torque * self.length)
