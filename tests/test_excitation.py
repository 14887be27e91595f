import numpy as np
import pytest

from semidamp import InputError
from semidamp.excitation import HarmonicMotion, MultiharmonicMotion, SampledMotion

PSI = np.linspace(0, 2 * np.pi, 777)


def test_harmonic_motion_velocity():
    m = HarmonicMotion(0.01, 3.0)
    assert np.allclose(m.velocity(PSI), 2 * np.pi * 3.0 * 0.01 * np.cos(PSI))
    assert m.stroke() == (-0.01, 0.01)


def test_multiharmonic_rate_is_the_derivative():
    m = MultiharmonicMotion(4.0, cos=(0.0, 0.002), sin=(0.01, 0.0, 0.001), mean=0.001)
    h = 1e-6
    fd = (m.displacement(PSI + h) - m.displacement(PSI - h)) / (2 * h)
    assert np.allclose(m.rate(PSI), fd, atol=1e-9)
    assert m.displacement(0.0) == pytest.approx(0.003)


def _write(path, header, rows):
    path.write_text(header + "\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in rows) + "\n")


def test_sampled_record_in_azimuth_reproduces_a_harmonic(tmp_path):
    deg = np.arange(0, 360, 2.0)
    path = tmp_path / "lag.csv"
    _write(path, "azimuth_deg,displacement_m", zip(deg, 0.01 * np.sin(np.radians(deg)), strict=True))
    m = SampledMotion.from_csv(path, frequency=3.0)
    exact = HarmonicMotion(0.01, 3.0)
    assert np.max(np.abs(m.displacement(PSI) - exact.displacement(PSI))) < 1e-8
    assert np.max(np.abs(m.velocity(PSI) - exact.velocity(PSI))) < 1e-5 * 0.19


def test_sampled_record_in_time_sets_the_frequency(tmp_path):
    t = np.arange(0, 0.25, 0.25 / 200)
    path = tmp_path / "lag.csv"
    _write(path, "time_s,displacement_m", zip(t, 0.004 * np.cos(2 * np.pi * 4.0 * t), strict=True))
    m = SampledMotion.from_csv(path)
    assert m.frequency == pytest.approx(4.0)
    assert m.velocity(np.pi / 2) == pytest.approx(-0.004 * 2 * np.pi * 4.0, rel=1e-6)


def test_sampled_record_must_be_periodic(tmp_path):
    path = tmp_path / "bad.csv"
    _write(path, "azimuth_deg,displacement_m", [(0, 0.0), (90, 0.01), (180, 0.0), (270, -0.01), (360, 0.002)])
    with pytest.raises(InputError, match="not periodic"):
        SampledMotion.from_csv(path, frequency=3.0)


def test_sampled_record_header_is_checked(tmp_path):
    path = tmp_path / "bad.csv"
    _write(path, "angle,y", [(0, 0.0)] * 5)
    with pytest.raises(InputError, match="azimuth_deg,displacement_m"):
        SampledMotion.from_csv(path, frequency=3.0)
