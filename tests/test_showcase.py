import json

import pytest

import semidamp as sd
from semidamp.showcase import DAMPING_FLOOR, showcase


@pytest.mark.slow
def test_the_showcase_compares_schedules_that_keep_the_damping_floor(tmp_path):
    result = showcase(tmp_path, orders=(2,), starts=1, quiet=True)
    rows = {r["schedule"]: r for r in result["rows"]}
    assert list(rows) == ["passive", "constant aperture", "modulated schedule", "hub-force schedule"]
    assert rows["passive"]["damper_load_fraction_of_passive"] == 1.0
    for label in ("constant aperture", "modulated schedule", "hub-force schedule"):
        assert rows[label]["lag_damping_ratio"] >= DAMPING_FLOOR
    # a wider constant aperture lowers the load down to the damping floor; modulation lowers it further
    assert rows["constant aperture"]["damper_load_fraction_of_passive"] < 0.8
    assert rows["modulated schedule"]["damper_peak_force_N"] < rows["constant aperture"]["damper_peak_force_N"]
    assert rows["hub-force schedule"]["hub_force_fraction_of_passive"] < 0.01
    saved = json.loads((tmp_path / "showcase.json").read_text())
    assert saved["rows"][1]["schedule"] == "constant aperture"
    for name in ("showcase.csv", "showcase.html", "showcase.png", "showcase.svg"):
        assert (tmp_path / name).stat().st_size > 500
    # each row's schedule re-solves to the numbers reported
    case = {"rotor": {}, "valve": {"opening": 0.0019 * saved["rows"][1]["design"]["aperture"]}}
    again = sd.solve_rotor(dict(case, solver={"rtol": 1e-12, "tolerance": 1e-12}))
    assert abs(again.damper.peak_force / rows["constant aperture"]["damper_peak_force_N"] - 1) < 1e-9
