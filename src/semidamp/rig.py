"""Test-rig records of a damper under periodic stroking: read, checked, reduced to one cycle.

A record is a CSV file with the columns ``time_s,displacement_m,force_N`` (several cycles
of a test) or ``azimuth_deg,displacement_m,force_N`` (one cycle, already averaged; then the
stroking frequency must be given). Other columns are ignored, so the grid written by
``semidamp solve --csv`` is a record too. The force follows MODEL.md's sign convention
(F_D = A_P dp, positive when the piston is pushed towards chamber 1).

A time record is reduced to its periodic part: the period comes from the test's frequency
or from the displacement (a least-squares sine fit, free in frequency), whole cycles are
counted back from the record's end, the cycles that still differ from the settled ones by
more than three times the cycle-to-cycle scatter are the start-up and are dropped, and the
rest are averaged. The azimuth origin is moved so that the fundamental of the stroke is a
pure sine, as ``excitation.kind = "harmonic"`` has it.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semidamp.errors import InputError

TWO_PI = 2.0 * math.pi

#: Fewest samples in one cycle: 16 resolve the 4R harmonics of a loop with a margin.
MIN_POINTS_PER_CYCLE = 16

#: Most points of the averaged cycle the fit compares (beyond 360 the comparison gains nothing).
MAX_POINTS = 360

#: Highest order of the stroke's Fourier series the model is driven with.
MAX_STROKE_ORDER = 12

#: A cycle is the start-up when its force differs from the settled cycles' mean by more than
#: this many times the settled cycles' own scatter.
START_UP_FACTOR = 3.0

#: A stroke harmonic is kept when it is above this fraction of the fundamental (and above
#: the record's noise): below it is rounding in the record, not motion.
STROKE_HARMONIC_FLOOR = 1e-6


@dataclass(frozen=True)
class Record:
    """One test's periodic cycle: the stroke and the force at azimuths ``azimuth`` (rad)."""

    path: Path
    frequency: float  # Hz
    azimuth: np.ndarray  # rad in [0, 2 pi), the model's azimuth of each sample
    displacement: np.ndarray  # m
    force: np.ndarray  # N
    kind: str  # "time" or "azimuth"
    cycles_used: int = 1
    cycles_dropped: int = 0
    force_scatter: float = 0.0  # N, rms cycle-to-cycle deviation from the averaged cycle
    displacement_scatter: float = 0.0  # m
    settled: bool = True  # False when even the last cycles differ by more than their scatter

    @property
    def name(self) -> str:
        return self.path.stem

    @property
    def points(self) -> int:
        return int(self.azimuth.size)

    def stroke(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(mean, cos, sin) of the stroke's Fourier series, orders 1..K (m): the orders above
        the record's noise and above rounding, the rest zero."""
        return stroke_series(self.azimuth, self.displacement, self.displacement_noise)

    @property
    def displacement_noise(self) -> float:
        """Noise of one averaged displacement sample (m): the scatter over the cycles averaged,
        or, for one cycle, what a Fourier series of order 12 leaves."""
        if self.cycles_used > 1:
            return self.displacement_scatter / math.sqrt(self.cycles_used)
        return float(np.std(self.displacement - _fourier_fit(self.azimuth, self.displacement, _order_for(self))[0]))

    def excitation(self) -> dict:
        """The ``[excitation]`` table of a case driven by this record's stroke: harmonic for a
        pure sine, else multiharmonic (the stroke's Fourier series, band-limited, so the
        velocity is the exact derivative of the displacement without the record's noise)."""
        mean, cos, sin = self.stroke()
        higher = np.any(cos[1:] != 0.0) or np.any(sin[1:] != 0.0)
        if mean == 0.0 and cos[0] == 0.0 and not higher and sin[0] > 0.0:
            return {"kind": "harmonic", "amplitude": float(sin[0]), "frequency": self.frequency}
        last = int(np.max(np.nonzero((cos != 0.0) | (sin != 0.0))[0], initial=0)) + 1
        return {"kind": "multiharmonic", "frequency": self.frequency, "mean": float(mean),
                "cos": [float(c) for c in cos[:last]], "sin": [float(s) for s in sin[:last]]}

    def harmonics(self, orders: int) -> tuple[np.ndarray, np.ndarray]:
        """(F_C,0..K, F_S,0..K) of the averaged force (MODEL.md's convention; F_S,0 = 0)."""
        coefficients = _fourier_fit(self.azimuth, self.force, orders)[1]
        cos = np.concatenate(([coefficients[0]], coefficients[1::2]))
        sin = np.concatenate(([0.0], coefficients[2::2]))
        return cos, sin

    def work_per_cycle(self) -> float:
        """W_PC = closed integral of F dy_P (J), from the force's harmonics and the stroke's series."""
        mean, cos, sin = self.stroke()
        f_cos, f_sin = self.harmonics(cos.size)
        k = np.arange(1, cos.size + 1)
        return float(math.pi * np.sum(k * (f_cos[1:] * sin - f_sin[1:] * cos)))


def _order_for(record: Record) -> int:
    return max(1, min(MAX_STROKE_ORDER, (record.points - 1) // 2 - 1))


def _fourier_fit(psi: np.ndarray, values: np.ndarray, orders: int) -> tuple[np.ndarray, np.ndarray]:
    """(fitted values, [c0, c1, s1, c2, s2, ...]) of a least-squares Fourier series (any grid)."""
    k = np.arange(1, orders + 1)
    basis = np.empty((psi.size, 2 * orders + 1))
    basis[:, 0] = 1.0
    basis[:, 1::2] = np.cos(np.outer(psi, k))
    basis[:, 2::2] = np.sin(np.outer(psi, k))
    coefficients = np.linalg.lstsq(basis, values, rcond=None)[0]
    return basis @ coefficients, coefficients


def stroke_series(psi: np.ndarray, displacement: np.ndarray, noise: float,
                  orders: int = MAX_STROKE_ORDER) -> tuple[float, np.ndarray, np.ndarray]:
    """(mean, cos[1..K], sin[1..K]) of a stroke, each coefficient set to zero unless it is
    above four standard errors of the record's noise and above rounding."""
    orders = max(1, min(orders, (psi.size - 1) // 2 - 1))
    _, c = _fourier_fit(psi, displacement, orders)
    mean, cos, sin = c[0], c[1::2].copy(), c[2::2].copy()
    fundamental = math.hypot(cos[0], sin[0])
    standard_error = noise * math.sqrt(2.0 / psi.size)
    floor = max(4.0 * standard_error, STROKE_HARMONIC_FLOOR * fundamental)
    cos[np.abs(cos) <= floor] = 0.0
    sin[np.abs(sin) <= floor] = 0.0
    if abs(mean) <= max(4.0 * noise / math.sqrt(psi.size), STROKE_HARMONIC_FLOOR * fundamental):
        mean = 0.0
    return float(mean), cos, sin


def _read_columns(path: Path) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """(first column's name, first column, displacement, force) of a record, every number checked."""
    try:
        with path.open(newline="") as handle:
            lines = [(number, line) for number, line in enumerate(handle, start=1)
                     if line.strip() and not line.lstrip().startswith("#")]
    except OSError as exc:
        raise InputError(f"cannot read test record '{path}': {exc.strerror}.") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"test record '{path}' is not UTF-8 text (byte {exc.start}): save it as a plain CSV "
                         "file.") from None
    if not lines:
        raise InputError(f"test record '{path}' is empty.")
    header_line, header_text = lines[0]
    header = [h.strip().lower() for h in next(csv.reader([header_text]))]
    first = "time_s" if "time_s" in header else "azimuth_deg" if "azimuth_deg" in header else None
    if first is None or "displacement_m" not in header or "force_N".lower() not in header:
        raise InputError(f"test record '{path}', line {header_line}: the header must name the columns "
                         f"time_s (or azimuth_deg), displacement_m and force_N; got '{header_text.strip()}'.")
    columns = [header.index(name) for name in (first, "displacement_m", "force_n")]
    rows = []
    for number, line in lines[1:]:
        cells = next(csv.reader([line]))
        if len(cells) < len(header):
            raise InputError(f"test record '{path}', line {number}: {len(cells)} values, the header has "
                             f"{len(header)}.")
        row = []
        for name, column in zip((first, "displacement_m", "force_N"), columns, strict=True):
            text = cells[column].strip()
            try:
                value = float(text)
            except ValueError:
                raise InputError(f"test record '{path}', line {number}: {name} = '{text}' is not a number.") from None
            if not math.isfinite(value):
                raise InputError(f"test record '{path}', line {number}: {name} = {text} is not a finite number.")
            row.append(value)
        rows.append((number, row))
    if not rows:
        raise InputError(f"test record '{path}' has a header but no data.")
    data = np.array([row for _, row in rows])
    lines_of = np.array([number for number, _ in rows])
    steps = np.diff(data[:, 0])
    if np.any(steps <= 0.0):
        bad = int(np.argmax(steps <= 0.0)) + 1
        raise InputError(f"test record '{path}', line {lines_of[bad]}: {first} = {data[bad, 0]:g} does not "
                         f"increase (the line before has {data[bad - 1, 0]:g}); {first} must increase strictly.")
    return first, data[:, 0], data[:, 1], data[:, 2]


def detect_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """The stroking frequency (Hz) of a displacement record: the peak of its spectrum, refined
    by a least-squares fit of a sine with free frequency (unbiased for a sine in white noise)."""
    from scipy.optimize import least_squares

    uniform = np.linspace(t[0], t[-1], t.size)
    values = np.interp(uniform, t, y) - np.mean(y)
    spectrum = np.abs(np.fft.rfft(values * np.hanning(values.size), n=8 * values.size))
    frequencies = np.fft.rfftfreq(8 * values.size, uniform[1] - uniform[0])
    spectrum[frequencies < 0.5 / (t[-1] - t[0])] = 0.0  # less than half a cycle in the record
    guess = frequencies[int(np.argmax(spectrum))]
    if guess <= 0.0:
        raise InputError("no periodic stroke found in the displacement.")

    def residual(p):
        return p[0] + p[1] * np.cos(TWO_PI * p[3] * t) + p[2] * np.sin(TWO_PI * p[3] * t) - y

    _, c = _fourier_fit(TWO_PI * guess * t, y, 1)
    fit = least_squares(residual, [c[0], c[1], c[2], guess], x_scale=[np.ptp(y), np.ptp(y), np.ptp(y), guess])
    return float(fit.x[3])


def read_record(path: str | Path, frequency: float | None = None) -> Record:
    """A test record reduced to one averaged cycle (see the module's description).

    ``frequency`` (Hz) is the test's stroking frequency: required for an azimuth record,
    optional for a time record (detected from the displacement; when given, it must agree
    with the record's to 2 %).
    """
    path = Path(path)
    first, x, displacement, force = _read_columns(path)
    if frequency is not None and not (isinstance(frequency, int | float) and frequency > 0.0
                                      and math.isfinite(frequency)):
        raise InputError(f"test record '{path}': frequency = {frequency!r} must be a number > 0 (Hz).")
    if first == "azimuth_deg":
        return _azimuth_record(path, x, displacement, force, frequency)
    return _time_record(path, x, displacement, force, frequency)


def _azimuth_record(path, azimuth_deg, displacement, force, frequency) -> Record:
    if frequency is None:
        raise InputError(f"test record '{path}' is in azimuth (one cycle): give the test's frequency in Hz.")
    if azimuth_deg[0] < 0.0 or azimuth_deg[-1] > 360.0:
        raise InputError(f"test record '{path}': azimuth_deg must lie within [0, 360], got "
                         f"{azimuth_deg[0]:g} .. {azimuth_deg[-1]:g}.")
    if azimuth_deg[-1] - azimuth_deg[0] < 360.0 * (1.0 - 2.0 / azimuth_deg.size):
        raise InputError(f"test record '{path}': an azimuth record holds one full cycle; azimuth_deg spans only "
                         f"{azimuth_deg[0]:g} .. {azimuth_deg[-1]:g} deg.")
    if azimuth_deg[-1] == 360.0 and azimuth_deg[0] == 0.0:  # the closing sample repeats the first
        azimuth_deg, displacement, force = azimuth_deg[:-1], displacement[:-1], force[:-1]
    if azimuth_deg.size < MIN_POINTS_PER_CYCLE:
        raise InputError(f"test record '{path}': {azimuth_deg.size} points in the cycle; at least "
                         f"{MIN_POINTS_PER_CYCLE} are needed.")
    return Record(path, float(frequency), np.radians(azimuth_deg), displacement, force, "azimuth")


def _time_record(path, t, displacement, force, frequency) -> Record:
    from scipy.interpolate import CubicSpline

    if t.size < MIN_POINTS_PER_CYCLE:
        raise InputError(f"test record '{path}': {t.size} samples; a time record needs at least "
                         f"{MIN_POINTS_PER_CYCLE} per cycle.")
    if np.ptp(displacement) == 0.0:
        raise InputError(f"test record '{path}': the displacement does not change: there is no stroke to fit.")
    try:
        measured = detect_frequency(t, displacement)
    except InputError as exc:
        raise InputError(f"test record '{path}': {exc}") from None
    span = t[-1] - t[0]
    if frequency is None:
        frequency = measured
    elif abs(frequency - measured) > 0.02 * frequency:
        raise InputError(f"test record '{path}': frequency = {frequency:g} Hz disagrees with the record's stroke, "
                         f"which repeats at {measured:.6g} Hz.")
    period = 1.0 / frequency
    cycles = int(math.floor(span / period * (1.0 + 1e-9)))
    if cycles < 1:
        raise InputError(f"test record '{path}': no full period: the record spans {span:g} s, one period at "
                         f"{frequency:g} Hz is {period:g} s.")
    per_cycle = (t.size - 1) / (span / period)
    if per_cycle < MIN_POINTS_PER_CYCLE:
        raise InputError(f"test record '{path}': {per_cycle:.1f} samples per cycle; at least {MIN_POINTS_PER_CYCLE} "
                         "are needed to resolve the loop.")
    points = int(min(MAX_POINTS, math.floor(per_cycle)))
    start = t[-1] - cycles * period  # whole cycles counted back from the end
    phase = TWO_PI * np.arange(points) / points
    times = start + (np.arange(cycles)[:, None] + phase[None, :] / TWO_PI) * period
    # cubic interpolation: its error at the record's own spacing is far below any noise
    y_cycles = CubicSpline(t, displacement)(times)
    f_cycles = CubicSpline(t, force)(times)
    reference = f_cycles[cycles // 2:].mean(axis=0)
    deviation = np.sqrt(np.mean((f_cycles - reference) ** 2, axis=1))
    settled_scatter = float(np.median(deviation[cycles // 2:])) if cycles > 1 else 0.0
    threshold = START_UP_FACTOR * settled_scatter + 1e-9 * np.max(np.abs(reference))
    outside = np.nonzero(deviation > threshold)[0]
    outside = outside[outside < cycles // 2]  # only the leading cycles can be start-up
    dropped = int(outside.max()) + 1 if outside.size else 0
    kept_f, kept_y = f_cycles[dropped:], y_cycles[dropped:]
    mean_f, mean_y = kept_f.mean(axis=0), kept_y.mean(axis=0)
    used = cycles - dropped
    force_scatter = float(np.sqrt(np.mean((kept_f - mean_f) ** 2) * used / max(used - 1, 1)))
    displacement_scatter = float(np.sqrt(np.mean((kept_y - mean_y) ** 2) * used / max(used - 1, 1)))
    settled = used < 2 or float(np.sqrt(np.mean((kept_f[-1] - kept_f[0]) ** 2))) <= (
        START_UP_FACTOR * math.sqrt(2.0) * force_scatter + 1e-9 * np.max(np.abs(mean_f)))
    _, c = _fourier_fit(phase, mean_y, 1)
    shift = math.atan2(c[1], c[2])  # y = A sin(phase + shift): the model's psi is phase + shift
    azimuth = np.mod(phase + shift, TWO_PI)
    return Record(path, float(frequency), azimuth, mean_y, mean_f, "time", used, dropped, force_scatter,
                  displacement_scatter, bool(settled))
