"""Periodic valve-activity families p_bar(psi) (paper Sec. IV.B).

An activity is the normalized value of one active valve parameter,
``p_V,A(psi) = p_V,A,0 * p_bar(psi)``, 2 pi-periodic in the azimuth psi (radians).
Each family knows its value and slope at psi and where its extremes are, so a
valve can check that the parameter stays physical before any solve.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from semidamp.errors import InputError, require_finite

TWO_PI = 2.0 * np.pi
#: Highest harmonic order an activity may have (a valve cannot follow more, and the
#: solver must resolve it).
MAX_ORDER = 64


class AbstractActivity(ABC):
    """A 2 pi-periodic normalized activity p_bar(psi)."""

    period: float = TWO_PI
    #: Physical reference value p_V,A,0 replacing the valve's own, or None.
    reference: float | None = None

    @abstractmethod
    def value(self, psi: np.ndarray | float) -> np.ndarray:
        """Normalized activity p_bar at azimuth psi (rad)."""

    @abstractmethod
    def slope(self, psi: np.ndarray | float) -> np.ndarray:
        """d p_bar / d psi at azimuth psi (rad), per radian."""

    def extremes(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((psi_min, p_min), (psi_max, p_max)) over one period, psi in rad."""
        return _sampled_extremes(self.value, 2048)

    @property
    def is_constant(self) -> bool:
        return False

    def kinks(self) -> np.ndarray:
        """Azimuths (rad) in (0, 2 pi) where p_bar is not smooth (C^1 only or less)."""
        return np.empty(0)


def _sampled_extremes(function, samples: int) -> tuple[tuple[float, float], tuple[float, float]]:
    from scipy.optimize import minimize_scalar  # imported here: scipy.optimize takes a third of a second

    psi = np.linspace(0.0, TWO_PI, samples, endpoint=False)
    values = function(psi)
    h = TWO_PI / samples
    out = []
    for sign, index in ((1.0, int(np.argmin(values))), (-1.0, int(np.argmax(values)))):
        centre = psi[index]
        res = minimize_scalar(
            lambda p, s=sign: s * float(function(p)),
            bounds=(centre - h, centre + h),
            method="bounded",
            options={"xatol": 1e-12},
        )
        best = (float(res.x), float(function(res.x)))
        if sign * best[1] > sign * values[index]:
            best = (float(centre), float(values[index]))
        out.append((best[0] % TWO_PI, best[1]))
    return out[0], out[1]


@dataclass(frozen=True)
class ConstantActivity(AbstractActivity):
    """A passive valve: p_bar(psi) = level."""

    level: float = 1.0

    def value(self, psi):
        return np.full(np.shape(psi), self.level, dtype=float)

    def slope(self, psi):
        return np.zeros(np.shape(psi))

    def extremes(self):
        return (0.0, self.level), (0.0, self.level)

    @property
    def is_constant(self) -> bool:
        return True


@dataclass(frozen=True)
class PiecewiseCubicActivity(AbstractActivity):
    """Piecewise zero-slope cubic through control points (paper Eqs. 22-25, 29).

    ``p_bar = 1 + chi(psi)``; on [psi_j, psi_j+1] with s = (psi - psi_j)/(psi_j+1 - psi_j),
    ``chi = p_j + (p_j+1 - p_j)(3 s^2 - 2 s^3)``: C^1 with zero slope at every control
    point, so each segment is monotone and the extremes are control points.
    ``azimuth`` is in radians with the first at 0 and the last at 2 pi, and the first and
    last perturbations equal (periodicity).
    """

    azimuth: tuple[float, ...]
    perturbation: tuple[float, ...]

    def __post_init__(self) -> None:
        psi = np.asarray(self.azimuth, dtype=float)
        p = np.asarray(self.perturbation, dtype=float)
        if psi.ndim != 1 or psi.size < 2 or psi.shape != p.shape:
            raise InputError(
                "activity.azimuth_deg and activity.perturbation must be lists of equal length >= 2, "
                f"got {psi.size} and {p.size} values."
            )
        if not (np.all(np.isfinite(psi)) and np.all(np.isfinite(p))):
            raise InputError("activity.azimuth_deg and activity.perturbation must be finite numbers.")
        if abs(psi[0]) > 1e-12 or abs(psi[-1] - TWO_PI) > 1e-9:
            raise InputError(
                f"activity.azimuth_deg must start at 0 and end at 360 deg, got "
                f"{np.degrees(psi[0]):g} ... {np.degrees(psi[-1]):g} deg."
            )
        steps = np.diff(psi)
        if np.any(steps <= 0):
            j = int(np.argmax(steps <= 0))
            raise InputError(
                f"activity.azimuth_deg must be strictly increasing: {np.degrees(psi[j]):g} deg "
                f"is followed by {np.degrees(psi[j + 1]):g} deg."
            )
        if p[0] != p[-1]:
            raise InputError(
                f"activity.perturbation must be periodic: the first value {p[0]:g} and the last "
                f"value {p[-1]:g} (at 0 and 360 deg) must be equal."
            )
        psi[0], psi[-1] = 0.0, TWO_PI
        object.__setattr__(self, "azimuth", tuple(psi))
        object.__setattr__(self, "perturbation", tuple(p))

    @classmethod
    def from_degrees(cls, azimuth_deg: Sequence[float], perturbation: Sequence[float]):
        return cls(tuple(np.radians(np.asarray(azimuth_deg, dtype=float))), tuple(perturbation))

    def _segment(self, psi):
        knots = np.asarray(self.azimuth)
        psi = np.mod(np.asarray(psi, dtype=float), TWO_PI)
        j = np.clip(np.searchsorted(knots, psi, side="right") - 1, 0, knots.size - 2)
        width = knots[j + 1] - knots[j]
        s = (psi - knots[j]) / width
        p = np.asarray(self.perturbation)
        return s, p[j], p[j + 1] - p[j], width

    def value(self, psi):
        s, p0, dp, _ = self._segment(psi)
        return 1.0 + p0 + dp * s * s * (3.0 - 2.0 * s)

    def slope(self, psi):
        s, _, dp, width = self._segment(psi)
        return dp * 6.0 * s * (1.0 - s) / width

    def kinks(self):
        # The second derivative jumps at every interior control point.
        return np.asarray(self.azimuth[1:-1])

    def extremes(self):
        p = 1.0 + np.asarray(self.perturbation)
        i, k = int(np.argmin(p)), int(np.argmax(p))
        return (self.azimuth[i] % TWO_PI, float(p[i])), (self.azimuth[k] % TWO_PI, float(p[k]))


@dataclass(frozen=True)
class MultiharmonicActivity(AbstractActivity):
    """Multiharmonic (HHC) activity, normalized form (paper Eq. 27).

    ``p_bar = 1 + sum_k [cos_k cos(k psi) + sin_k sin(k psi)]``, k = 1..N. The absolute
    form (Eq. 26) and the amplitude-phase form are classmethods.
    """

    cos: tuple[float, ...] = ()
    sin: tuple[float, ...] = ()
    reference: float | None = None

    def __post_init__(self) -> None:
        c = [require_finite(f"activity.cos[{i}]", v) for i, v in enumerate(self.cos)]
        s = [require_finite(f"activity.sin[{i}]", v) for i, v in enumerate(self.sin)]
        n = max(len(c), len(s))
        if n == 0:
            raise InputError("a multiharmonic activity needs at least one of activity.cos, activity.sin.")
        object.__setattr__(self, "cos", tuple(c + [0.0] * (n - len(c))))
        object.__setattr__(self, "sin", tuple(s + [0.0] * (n - len(s))))

    @classmethod
    def from_absolute(cls, mean: float, cos: Sequence[float], sin: Sequence[float]):
        """Eq. 26: ``p = p_0 + sum_k [p_C,k cos k psi + p_S,k sin k psi]`` in physical units."""
        mean = require_finite("activity.mean", mean)
        if mean == 0.0:
            raise InputError("activity.mean (p_i,0 of Eq. 26) must be nonzero.")
        return cls(tuple(np.asarray(cos, float) / mean), tuple(np.asarray(sin, float) / mean), reference=mean)

    @classmethod
    def from_amplitude_phase(cls, amplitude: Sequence[float], phase: Sequence[float]):
        """Amplitude-phase form: cos_k = A_k cos(phi_k), sin_k = A_k sin(phi_k), phi_k in rad."""
        a = np.asarray(amplitude, dtype=float)
        phi = np.asarray(phase, dtype=float)
        if a.shape != phi.shape:
            raise InputError("activity.amplitude and activity.phase_deg must have equal length.")
        return cls(tuple(a * np.cos(phi)), tuple(a * np.sin(phi)))

    @property
    def orders(self) -> np.ndarray:
        return np.arange(1, len(self.cos) + 1)

    def value(self, psi):
        psi = np.asarray(psi, dtype=float)
        k = self.orders.reshape((-1,) + (1,) * psi.ndim)
        c = np.asarray(self.cos).reshape(k.shape)
        s = np.asarray(self.sin).reshape(k.shape)
        return 1.0 + np.sum(c * np.cos(k * psi) + s * np.sin(k * psi), axis=0)

    def slope(self, psi):
        psi = np.asarray(psi, dtype=float)
        k = self.orders.reshape((-1,) + (1,) * psi.ndim)
        c = np.asarray(self.cos).reshape(k.shape)
        s = np.asarray(self.sin).reshape(k.shape)
        return np.sum(k * (s * np.cos(k * psi) - c * np.sin(k * psi)), axis=0)

    def extremes(self):
        return _sampled_extremes(self.value, 256 * len(self.cos))


#: Readings of the phase of Eq. 30 (the ``activity.phase_convention`` key).
PHASE_CONVENTIONS = ("eq30", "shift")


@dataclass(frozen=True)
class SingleHarmonicActivity(AbstractActivity):
    """Single harmonic of Eq. 30, in one of two readings of its phase.

    ``convention="eq30"`` (the default) is the equation exactly as printed,
    ``p_bar = 1 + amplitude cos(order psi + phase / order)``; ``convention="shift"`` is
    ``p_bar = 1 + amplitude cos(order (psi + phase / order)) = 1 + amplitude cos(order psi + phase)``,
    the reading that fits the paper's text ("phi_X / k is the actual relative phase angle")
    and its Fig. 13, where a sweep of phi_X over [0, 2 pi) closes every loop. ``phase``
    (phi_X) is in rad.
    """

    order: int
    amplitude: float
    phase: float = 0.0
    convention: str = "eq30"

    def __post_init__(self) -> None:
        if isinstance(self.order, bool) or not isinstance(self.order, int | np.integer) or self.order < 1:
            raise InputError(f"activity.order must be an integer >= 1, got {self.order!r}.")
        if self.order > MAX_ORDER:
            raise InputError(f"activity.order = {self.order} is not allowed: it must be <= {MAX_ORDER}.")
        require_finite("activity.amplitude", self.amplitude)
        require_finite("activity.phase_deg", self.phase, "rad")
        if self.convention not in PHASE_CONVENTIONS:
            raise InputError(
                f"activity.phase_convention = {self.convention!r} is unknown; allowed: {', '.join(PHASE_CONVENTIONS)}."
            )

    @property
    def offset(self) -> float:
        """The angle added to ``order psi``: phi_X / k (``eq30``) or phi_X (``shift``), rad."""
        return self.phase / self.order if self.convention == "eq30" else self.phase

    def _angle(self, psi):
        return self.order * np.asarray(psi, dtype=float) + self.offset

    def value(self, psi):
        if type(psi) is float:  # (one azimuth, as packing asks: NumPy on a scalar costs a microsecond)
            return 1.0 + self.amplitude * math.cos(self.order * psi + self.offset)
        return 1.0 + self.amplitude * np.cos(self._angle(psi))

    def slope(self, psi):
        return -self.amplitude * self.order * np.sin(self._angle(psi))

    def extremes(self):
        a = abs(self.amplitude)
        # cos(angle) = -1 at angle = pi (amplitude > 0) or 0 (amplitude < 0).
        lo_angle = np.pi if self.amplitude >= 0 else 0.0
        psi_lo = ((lo_angle - self.offset) / self.order) % TWO_PI
        psi_hi = ((lo_angle + np.pi - self.offset) / self.order) % TWO_PI
        return (float(psi_lo), 1.0 - a), (float(psi_hi), 1.0 + a)


@dataclass(frozen=True)
class SaturatedActivity(AbstractActivity):
    """An activity clipped to [lower, upper]: what a user asks for to allow saturation."""

    inner: AbstractActivity
    lower: float
    upper: float = np.inf

    def __post_init__(self) -> None:
        require_finite("activity.minimum", self.lower)
        if not self.lower < self.upper:
            raise InputError(
                f"activity.minimum = {self.lower:g} must be below activity.maximum = {self.upper:g}."
            )

    @property
    def reference(self) -> float | None:  # type: ignore[override]
        return self.inner.reference

    def value(self, psi):
        return np.clip(self.inner.value(psi), self.lower, self.upper)

    def slope(self, psi):
        v = self.inner.value(psi)
        return np.where((v > self.lower) & (v < self.upper), self.inner.slope(psi), 0.0)

    def kinks(self):
        """The inner activity's kinks and the azimuths where the clipping starts or ends."""
        from scipy.optimize import brentq

        n = 4096
        psi = np.linspace(0.0, TWO_PI, n + 1)
        roots = [self.inner.kinks()]
        for bound in (self.lower, self.upper):
            if not np.isfinite(bound):
                continue
            gap = self.inner.value(psi) - bound
            for j in np.flatnonzero(np.sign(gap[:-1]) * np.sign(gap[1:]) < 0):
                roots.append([brentq(lambda p, b=bound: float(self.inner.value(p)) - b, psi[j], psi[j + 1],
                                     xtol=1e-14)])
        return np.unique(np.concatenate(roots))

    def extremes(self):
        (a, lo), (b, hi) = self.inner.extremes()
        return (a, float(np.clip(lo, self.lower, self.upper))), (b, float(np.clip(hi, self.lower, self.upper)))
