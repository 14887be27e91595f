import pytest

from semidamp.text import counted, number, quantities, quantity


@pytest.mark.parametrize(
    ("value", "text"),
    [(15924.3, "15920"), (13804.0, "13800"), (7594.27, "7594"), (435.995, "436.0"), (469.184, "469.2"),
     (0.084679, "0.08468"), (9999.6, "10000"), (-55.06, "-55.06"), (0.0, "0"), (1.3051e-11, "1.305e-11"),
     (2.6e9, "2.600e+09"), (0.001, "0.001000"), (float("nan"), "nan")],
)
def test_one_format_and_four_significant_digits(value, text):
    assert number(value) == text


def test_quantities_share_the_format():
    assert quantities([15924.3, 13804.0, 7594.27], "N") == "15920 N, 13800 N, 7594 N"
    assert quantity(435.995, "J") == "436.0 J" and quantity(2.0) == "2.000"


def test_a_count_of_one_is_singular():
    assert counted(1, "Newton iteration") == "1 Newton iteration"
    assert counted(0, "period") == "0 periods" and counted(3, "period") == "3 periods"
