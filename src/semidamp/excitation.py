"""Periodic piston motions y_P(psi), psi = 2 pi f t.

Each motion knows its frequency f (Hz), its displacement (m) and its azimuth rate
dy_P/dpsi (m/rad); the velocity is dy_P/dt = 2 pi f dy_P/dpsi.
"""

from __future__ import annotations

import csv
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from semidamp.errors import InputError, require_finite, require_positive

TWO_PI = 2.0 * np.pi


class AbstractExcitation(ABC):
    """A 2 pi-periodic piston motion."""

    frequency: float  # Hz

    @property
    def angular_frequency(self) -> float:
        """Omega = 2 pi f in rad/s."""
        return TWO_PI * self.frequency

    @abstractmethod
    def displacement(self, psi: np.ndarray | float) -> np.ndarray:
        """y_P(psi) in m."""

    @abstractmethod
    def rate(self, psi: np.ndarray | float) -> np.ndarray:
        """dy_P/dpsi in m/rad."""

    def velocity(self, psi: np.ndarray | float) -> np.ndarray:
        """dy_P/dt in m/s."""
        return self.angular_frequency * self.rate(psi)

    def kinks(self) -> np.ndarray:
        """Azimuths (rad) in (0, 2 pi) where the motion is not smooth."""
        return np.empty(0)

    def stroke(self) -> tuple[float, float]:
        """(y_min, y_max) over one period, in m; kept on the motion (it is immutable, and a
        model's checks and scales ask for it several times: 0.3 ms each for a rotor's
        multiharmonic guess)."""
        cached = self.__dict__.get("_stroke")
        if cached is None:
            psi = np.linspace(0.0, TWO_PI, 4097)
            y = self.displacement(psi)
            cached = (float(y.min()), float(y.max()))
            object.__setattr__(self, "_stroke", cached)
        return cached


@dataclass(frozen=True)
class HarmonicMotion(AbstractExcitation):
    """y_P = Y sin(psi) (paper Sec. V.B)."""

    amplitude: float = 0.01  # m, Y_P
    frequency: float = 3.0  # Hz, f_P

    def __post_init__(self) -> None:
        require_positive("excitation.amplitude", self.amplitude, "m")
        require_positive("excitation.frequency", self.frequency, "Hz")

    def displacement(self, psi):
        return self.amplitude * np.sin(psi)

    def rate(self, psi):
        return self.amplitude * np.cos(psi)

    def stroke(self):
        return -self.amplitude, self.amplitude


@dataclass(frozen=True)
class MultiharmonicMotion(AbstractExcitation):
    """y_P = y_0 + sum_k [c_k cos(k psi) + s_k sin(k psi)], coefficients in m."""

    frequency: float
    cos: tuple[float, ...] = ()
    sin: tuple[float, ...] = ()
    mean: float = 0.0

    def __post_init__(self) -> None:
        require_positive("excitation.frequency", self.frequency, "Hz")
        c = [require_finite(f"excitation.cos[{i}]", v, "m") for i, v in enumerate(self.cos)]
        s = [require_finite(f"excitation.sin[{i}]", v, "m") for i, v in enumerate(self.sin)]
        n = max(len(c), len(s))
        if n == 0 or not any(c + s):
            raise InputError("a multiharmonic excitation needs a nonzero excitation.cos or excitation.sin.")
        object.__setattr__(self, "cos", tuple(c + [0.0] * (n - len(c))))
        object.__setattr__(self, "sin", tuple(s + [0.0] * (n - len(s))))
        require_finite("excitation.mean", self.mean, "m")

    def _basis(self, psi):
        psi = np.asarray(psi, dtype=float)
        k = np.arange(1, len(self.cos) + 1).reshape((-1,) + (1,) * psi.ndim)
        c = np.asarray(self.cos).reshape(k.shape)
        s = np.asarray(self.sin).reshape(k.shape)
        return k, c, s, psi

    def displacement(self, psi):
        k, c, s, psi = self._basis(psi)
        return self.mean + np.sum(c * np.cos(k * psi) + s * np.sin(k * psi), axis=0)

    def rate(self, psi):
        k, c, s, psi = self._basis(psi)
        return np.sum(k * (s * np.cos(k * psi) - c * np.sin(k * psi)), axis=0)


@dataclass(frozen=True)
class SampledMotion(AbstractExcitation):
    """A measured periodic displacement record, interpolated periodically.

    A periodic cubic spline (C^2) through the samples gives the displacement and,
    from the same spline, its derivative, so velocity and displacement stay consistent.
    ``azimuth`` in rad covers [0, 2 pi); a sample at 2 pi must repeat the one at 0.
    """

    azimuth: tuple[float, ...]
    samples: tuple[float, ...]
    frequency: float
    _spline: object = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require_positive("excitation.frequency", self.frequency, "Hz")
        psi = np.asarray(self.azimuth, dtype=float)
        y = np.asarray(self.samples, dtype=float)
        if psi.ndim != 1 or psi.shape != y.shape or psi.size < 4:
            raise InputError("a sampled excitation needs at least 4 (azimuth, displacement) pairs.")
        if not (np.all(np.isfinite(psi)) and np.all(np.isfinite(y))):
            raise InputError("a sampled excitation must hold finite numbers only.")
        if np.any(np.diff(psi) <= 0):
            raise InputError("the sampled excitation's azimuth must be strictly increasing.")
        if psi[0] < 0 or psi[-1] > TWO_PI + 1e-9:
            raise InputError("the sampled excitation's azimuth must lie within [0, 360] deg.")
        if abs(psi[-1] - TWO_PI) <= 1e-9:
            if abs(y[-1] - y[0]) > 1e-9 * max(np.ptp(y), 1e-300):
                raise InputError(
                    "the sampled excitation is not periodic: the displacement at 360 deg "
                    f"({y[-1]:g} m) differs from the one at 0 deg ({y[0]:g} m)."
                )
            psi, y = psi[:-1], y[:-1]
        from scipy.interpolate import CubicSpline

        knots = np.append(psi, psi[0] + TWO_PI)
        values = np.append(y, y[0])
        object.__setattr__(self, "_spline", CubicSpline(knots, values, bc_type="periodic"))

    @classmethod
    def from_csv(cls, path: str | Path, frequency: float | None = None) -> SampledMotion:
        """Read a record with columns ``azimuth_deg,displacement_m`` or ``time_s,displacement_m``.

        With a time column the record is one period; the frequency is 1/(period) where
        the period is taken as the time span plus one sample step unless the last sample
        repeats the first. ``frequency`` (Hz) is required with an azimuth column.
        """
        path = Path(path)
        try:
            with path.open(newline="") as handle:
                rows = list(csv.reader(row for row in handle if not row.lstrip().startswith("#")))
        except OSError as exc:
            raise InputError(f"cannot read excitation file '{path}': {exc.strerror}.") from None
        except UnicodeDecodeError as exc:
            raise InputError(f"excitation file '{path}' is not UTF-8 text (byte {exc.start}): save it as a plain "
                             "CSV file.") from None
        except csv.Error as exc:
            raise InputError(f"excitation file '{path}' is not a readable CSV file: {exc}.") from None
        if not rows:
            raise InputError(f"excitation file '{path}' is empty.")
        header = [h.strip().lower() for h in rows[0]]
        columns = {"azimuth_deg", "time_s"}
        if len(header) < 2 or header[0] not in columns or header[1] != "displacement_m":
            raise InputError(
                f"excitation file '{path}' must start with the header 'azimuth_deg,displacement_m' "
                f"or 'time_s,displacement_m', got '{','.join(rows[0])}'."
            )
        try:
            data = np.array([[float(v) for v in row[:2]] for row in rows[1:] if row], dtype=float)
        except ValueError as exc:
            raise InputError(f"excitation file '{path}': {exc}.") from None
        if data.ndim != 2 or data.shape[0] < 4:
            raise InputError(f"excitation file '{path}' needs at least 4 data rows.")
        x, y = data[:, 0], data[:, 1]
        if header[0] == "time_s":
            t = x - x[0]
            if np.any(np.diff(t) <= 0):
                raise InputError(f"excitation file '{path}': time_s must be strictly increasing.")
            step = t[1] - t[0]
            closes = abs(y[-1] - y[0]) <= 1e-12 * max(np.ptp(y), 1e-300)
            period = t[-1] if closes else t[-1] + step
            measured = 1.0 / period
            if frequency is not None and abs(frequency - measured) > 1e-6 * measured:
                raise InputError(
                    f"excitation.frequency = {frequency:g} Hz disagrees with the record's period "
                    f"{period:g} s ({measured:g} Hz)."
                )
            return cls(tuple(TWO_PI * t / period), tuple(y), measured)
        if frequency is None:
            raise InputError(f"excitation file '{path}' is in azimuth: give excitation.frequency in Hz.")
        return cls(tuple(np.radians(x)), tuple(y), frequency)

    @classmethod
    def from_samples(cls, azimuth_deg: Sequence[float], displacement: Sequence[float], frequency: float):
        return cls(tuple(np.radians(np.asarray(azimuth_deg, float))), tuple(displacement), frequency)

    def displacement(self, psi):
        return self._spline(np.mod(psi, TWO_PI))

    def rate(self, psi):
        return self._spline(np.mod(psi, TWO_PI), 1)

    def kinks(self):
        # The third derivative of a cubic spline jumps at every knot.
        return np.mod(np.asarray(self._spline.x[:-1]), TWO_PI)
