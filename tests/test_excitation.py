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


MOTIONS = [
    HarmonicMotion(0.008, 2.5),
    MultiharmonicMotion(4.0, cos=(0.0, 0.002), sin=(0.01, 0.0, 0.001), mean=0.001),
    SampledMotion.from_samples(np.arange(0, 360, 10.0), 0.01 * np.sin(np.radians(np.arange(0, 360, 10.0))) ** 3, 3.0),
]


@pytest.mark.parametrize("motion", MOTIONS, ids=lambda m: type(m).__name__)
def test_every_rate_is_the_derivative_of_its_displacement_relatively(motion):
    psi = np.linspace(0.05, 2 * np.pi - 0.05, 301)
    h = 1e-6
    fd = (motion.displacement(psi + h) - motion.displacement(psi - h)) / (2 * h)
    scale = np.max(np.abs(fd))
    np.testing.assert_allclose(motion.rate(psi), fd, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(motion.velocity(psi), 2 * np.pi * motion.frequency * motion.rate(psi), rtol=1e-15)
    assert motion.angular_frequency == 2 * np.pi * motion.frequency


@pytest.mark.parametrize("motion", MOTIONS, ids=lambda m: type(m).__name__)
def test_every_motion_is_periodic_and_its_stroke_is_its_range(motion):
    psi = np.linspace(0.0, 2 * np.pi, 200_001)
    y = motion.displacement(psi)
    for turns in (-2, 1, 3):
        np.testing.assert_allclose(motion.displacement(psi[::997] + turns * 2 * np.pi), y[::997], rtol=0,
                                   atol=1e-12 * np.ptp(y))
    low, high = motion.stroke()
    assert low == pytest.approx(y.min(), abs=1e-6 * np.ptp(y))
    assert high == pytest.approx(y.max(), abs=1e-6 * np.ptp(y))


def test_a_sampled_motion_has_kinks_at_its_knots_and_reads_a_closed_record():
    deg = np.arange(0, 361, 30.0)
    m = SampledMotion.from_samples(deg, 0.01 * np.cos(np.radians(deg)), 3.0)  # 360 repeats 0
    np.testing.assert_allclose(np.degrees(m.kinks()), deg[:-1], atol=1e-12)
    assert m.displacement(0.0) == pytest.approx(0.01, rel=1e-14)


def test_a_closed_time_record_takes_its_span_as_the_period(tmp_path):
    t = np.linspace(0.0, 0.5, 101)  # 2 Hz, last sample repeats the first
    path = tmp_path / "closed.csv"
    _write(path, "time_s,displacement_m", zip(t, 0.003 * np.sin(2 * np.pi * 2.0 * t) + 0.001, strict=True))
    m = SampledMotion.from_csv(path, frequency=2.0)
    assert m.frequency == pytest.approx(2.0, rel=1e-12)
    assert m.displacement(np.pi / 2) == pytest.approx(0.004, rel=1e-6)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: HarmonicMotion(0.0, 3.0), r"excitation.amplitude .*m"),
        (lambda: HarmonicMotion(0.01, -3.0), r"excitation.frequency .*Hz"),
        (lambda: MultiharmonicMotion(3.0, cos=(0.0,), sin=(0.0,)), "nonzero excitation.cos"),
        (lambda: MultiharmonicMotion(3.0, cos=(float("inf"),)), r"excitation.cos\[0\]"),
        (lambda: MultiharmonicMotion(3.0, sin=(0.01,), mean=float("nan")), "excitation.mean"),
        (lambda: MultiharmonicMotion(0.0, sin=(0.01,)), "excitation.frequency"),
        (lambda: SampledMotion.from_samples([0, 90, 180], [0, 1, 0], 3.0), "at least 4"),
        (lambda: SampledMotion.from_samples([0, 90, 90, 180], [0, 1, 0, 1], 3.0), "strictly increasing"),
        (lambda: SampledMotion.from_samples([0, 90, 180, 370], [0, 1, 0, 1], 3.0), r"within \[0, 360\]"),
        (lambda: SampledMotion.from_samples([-5, 90, 180, 270], [0, 1, 0, 1], 3.0), r"within \[0, 360\]"),
        (lambda: SampledMotion.from_samples([0, 90, 180, 270], [0, 1, float("nan"), 1], 3.0), "finite"),
        (lambda: SampledMotion.from_samples([0, 90, 180, 270], [0, 1, 0, 1], 0.0), "excitation.frequency"),
    ],
)
def test_bad_motions_are_refused_with_their_key(make, message):
    with pytest.raises(InputError, match=message):
        make()


@pytest.mark.parametrize(
    "content, frequency, message",
    [
        (b"", 3.0, "is empty"),
        (b"azimuth_deg,displacement_m\n0,0\n90,1\n", 3.0, "at least 4 data rows"),
        (b"azimuth_deg,displacement_m\n0,0\n90,x\n180,0\n270,1\n", 3.0, "could not convert"),
        (b"azimuth_deg,displacement_m\n0,0\n90,1\n180,0\n270,-1\n", None, "give excitation.frequency"),
        (b"time_s,displacement_m\n0,0\n0.1,1\n0.1,0\n0.3,-1\n", None, "strictly increasing"),
        (b"time_s,displacement_m\n0,0\n0.1,1\n0.2,0\n0.3,-1\n", 3.0, r"disagrees with the record's period 0.4 s"),
        (b"azimuth_deg,displacement_m\n0,0\n90,\xff\xfe\n", 3.0, "not UTF-8"),
    ],
)
def test_bad_records_are_refused_with_a_reason(tmp_path, content, frequency, message):
    path = tmp_path / "record.csv"
    path.write_bytes(content)
    with pytest.raises(InputError, match=message):
        SampledMotion.from_csv(path, frequency=frequency)


def test_a_missing_record_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot read excitation file"):
        SampledMotion.from_csv(tmp_path / "absent.csv", frequency=3.0)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: HarmonicMotion(-0.01, 3.0), "excitation.amplitude = -0.01 m is not allowed: it must be > 0."),
        (lambda: HarmonicMotion(0.01, 0.0), "excitation.frequency = 0 Hz is not allowed: it must be > 0."),
        (lambda: MultiharmonicMotion(-1.0, sin=(0.01,)),
         "excitation.frequency = -1 Hz is not allowed: it must be > 0."),
        (lambda: MultiharmonicMotion(3.0, sin=(0.01, float("nan"))),
         "excitation.sin[1] must be finite (in m), got nan."),
        (lambda: MultiharmonicMotion(3.0, cos=(0.0, float("inf"))),
         "excitation.cos[1] must be finite (in m), got inf."),
        (lambda: MultiharmonicMotion(3.0), "a multiharmonic excitation needs a nonzero excitation.cos or "
                                           "excitation.sin."),
        (lambda: MultiharmonicMotion(3.0, sin=(0.01,), mean=float("inf")), "excitation.mean must be finite (in m), "
                                                                            "got inf."),
        (lambda: SampledMotion.from_samples([0, 90, 180, 270], [0, 1, 0, 1], -2.0),
         "excitation.frequency = -2 Hz is not allowed: it must be > 0."),
        (lambda: SampledMotion((0.0, 1.0, 2.0, 3.0), (0.0, 1.0, 0.0), 3.0),
         "a sampled excitation needs at least 4 (azimuth, displacement) pairs."),
        (lambda: SampledMotion.from_samples([0, 90, 180, 360], [0.0, 0.01, 0.0, 0.001], 3.0),
         "the sampled excitation is not periodic: the displacement at 360 deg (0.001 m) differs from the one at "
         "0 deg (0 m)."),
    ],
)
def test_motions_are_checked_with_exact_messages(make, message):
    with pytest.raises(InputError) as error:
        make()
    assert str(error.value) == message


def test_a_multiharmonic_motion_pads_its_coefficients():
    m = MultiharmonicMotion(3.0, cos=(0.001,), sin=(0.0, 0.0, 0.002))
    assert m.cos == (0.001, 0.0, 0.0) and m.sin == (0.0, 0.0, 0.002)
    assert m.displacement(0.0) == pytest.approx(0.001, rel=1e-15)
    assert m.rate(0.0) == pytest.approx(3 * 0.002, rel=1e-15)


def test_a_periodic_record_at_360_deg_drops_its_repeated_sample():
    deg = [0, 90, 180, 270, 360]
    m = SampledMotion.from_samples(deg, [0.0, 0.01, 0.0, -0.01, 1e-13], 3.0)  # equal to 1e-9 of the range
    np.testing.assert_allclose(np.degrees(m.kinks()), [0, 90, 180, 270], atol=1e-12)


def test_a_record_with_comments_and_extra_columns_reads(tmp_path):
    path = tmp_path / "rig.csv"
    rows = "\n".join(f"{d},{float(0.01 * np.sin(np.radians(d)))!r},{d * 2}" for d in range(0, 360, 10))
    path.write_text("# rig record, 3 Hz\nazimuth_deg, displacement_m ,force_N\n" + rows + "\n\n")
    m = SampledMotion.from_csv(path, frequency=3.0)
    assert m.frequency == 3.0
    assert m.displacement(np.pi / 2) == pytest.approx(0.01, rel=1e-5)


def test_a_record_that_misses_periodicity_by_a_hair_of_its_range_is_refused():
    deg = [0, 90, 180, 270, 360]
    with pytest.raises(InputError, match="not periodic"):
        SampledMotion.from_samples(deg, [0.0, 0.01, 0.0, -0.01, 1e-10], 3.0)  # 5e-9 of the 0.02 m range


def test_records_with_indented_comments_and_windows_line_ends_read(tmp_path):
    path = tmp_path / "rig.csv"
    rows = "".join(f"{d},{float(0.01 * np.sin(np.radians(d)))!r}\r\n" for d in range(0, 360, 10))
    path.write_bytes(("   # rig, 3 Hz\r\nazimuth_deg,displacement_m\r\n" + rows).encode())
    m = SampledMotion.from_csv(path, frequency=3.0)
    assert m.displacement(np.pi / 2) == pytest.approx(0.01, rel=1e-5)
    single = tmp_path / "single.csv"
    single.write_text("azimuth_deg\n0\n")
    with pytest.raises(InputError, match="must start with the header 'azimuth_deg,displacement_m'"):
        SampledMotion.from_csv(single, frequency=3.0)


def test_sampled_messages_word_for_word(tmp_path):
    with pytest.raises(InputError) as error:
        SampledMotion.from_samples([0, 90, 180, 270], [0, 1, float("nan"), 1], 3.0)
    assert str(error.value) == "a sampled excitation must hold finite numbers only."
    path = tmp_path / "t.csv"
    path.write_text("time_s,displacement_m\n0,0\n0.1,1\n0.1,0\n0.3,-1\n")
    with pytest.raises(InputError) as error:
        SampledMotion.from_csv(path)
    assert str(error.value) == f"excitation file '{path}': time_s must be strictly increasing."


def test_a_motions_stroke_is_computed_once_and_is_its_range():
    motion = MultiharmonicMotion(3.0, (0.009, 0.0001), (-0.001, 0.0002), 0.003)
    first = motion.stroke()
    psi = np.linspace(0.0, 2 * np.pi, 4097)
    assert first == (float(motion.displacement(psi).min()), float(motion.displacement(psi).max()))
    calls = []
    original = MultiharmonicMotion.displacement

    def counting(self, psi):
        calls.append(1)
        return original(self, psi)

    MultiharmonicMotion.displacement = counting
    try:
        assert motion.stroke() == first and not calls  # the kept value, not a new sample
        assert MultiharmonicMotion(3.0, (0.002,), (0.0,), 0.0).stroke() == pytest.approx((-0.002, 0.002))
        assert calls  # another motion samples its own
    finally:
        MultiharmonicMotion.displacement = original
    assert motion == MultiharmonicMotion(3.0, (0.009, 0.0001), (-0.001, 0.0002), 0.003)  # still equal by value
