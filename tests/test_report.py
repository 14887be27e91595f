import csv
import re

import pytest
from matplotlib.figure import Figure

import semidamp as sd
from semidamp import paper, plotting
from semidamp.cli import main
from semidamp.report import reproduce


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    folder = tmp_path_factory.mktemp("paper")
    reproduce(folder, progress=False)
    return folder


def test_reproduce_writes_every_figure_its_data_and_the_report(out):
    for n in range(4, 17):
        for suffix in (".png", ".svg", ".csv", "_summary.csv"):
            assert (out / f"fig{n:02d}{suffix}").stat().st_size > 0
    assert not [p for p in out.iterdir() if p.name.startswith(".semidamp-")]  # no staging left behind
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 13
    assert "does not hold" not in page and page.count("holds") >= 11
    assert "This project's choice" in page and "markedly" in page


def _section(page, number):
    """The HTML of one figure's section, without its embedded image."""
    start = page.index(f"<section id='fig{number}'>")
    section = page[start:page.index("</section>", start)]
    return re.sub(r"src='data:image/png;base64,[^']*'", "src=''", section)


def test_report_tables_show_numerical_zeros_as_zero_and_one_number_format(out):
    page = (out / "report.html").read_text()
    fig7 = _section(page, 7)
    nominal = fig7[fig7.index("<td>nominal</td>"):]
    nominal = nominal[:nominal.index("</tr>")]
    cells = nominal.split("<td>")[6:]  # the harmonics 1R-8R
    assert [c.startswith("0 (&mdash;)") for c in cells] == [False, True] * 4  # even orders are zero
    assert "e-1" not in fig7 and "e+0" not in fig7  # plain notation for every number of the table
    for number in (8, 9, 10):
        section = _section(page, number)
        assert "<table class='numbers'>" not in section and "href='#fig7'" in section
    fig6 = _section(page, 6)
    assert "Control points" in fig6 and "peak [N]" not in fig6
    assert "7594 N" in _section(page, 4) and "436.0 J" in _section(page, 8)


def test_report_reads_on_narrow_screens(out):
    page = (out / "report.html").read_text()
    assert "name='viewport'" in page and "@media (max-width:900px)" in page
    assert "class='scroll'" in page and "white-space:nowrap" in page


def test_figure_csv_holds_the_numbers_behind_it(out):
    with (out / "fig08_summary.csv").open() as handle:
        rows = {row["case"]: row for row in csv.DictReader(handle)}
    assert float(rows["perturbed"]["work_per_cycle_J"]) > float(rows["nominal"]["work_per_cycle_J"])
    with (out / "fig07.csv").open() as handle:
        first = next(csv.DictReader(handle))
    assert set(first) >= {"case", "azimuth_deg", "force_N", "velocity_m_per_s", "valve_parameter"}


def test_every_paper_figure_renders_with_labelled_axes():
    study = paper.compute()
    for data in study.figures:
        fig = plotting.paper_figure(data)
        assert isinstance(fig, Figure)
        labels = [ax.get_xlabel() + ax.get_ylabel() for ax in fig.axes]
        assert any("[" in label for label in labels), data.number  # quantities with units


def test_plotting_api_takes_user_results():
    results = [sd.solve(), sd.solve({"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.2}})]
    for fig in (plotting.loops(results, "velocity", ["a", "b"]), plotting.loops(results, "displacement"),
                plotting.azimuth_history(results, ["a", "b"]), plotting.flow_balance(results, ["a", "b"]),
                plotting.argand(results, labels=["a", "b"]), plotting.argand_loops(results, closed=True),
                plotting.plot_result(results[1]), results[0].plot()):
        assert isinstance(fig, Figure) and fig.axes


def test_reproduce_command(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "p"), "--quiet"]) == 0
    assert "report.html" in capsys.readouterr().out
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["reproduce", "--out", str(blocker), "--quiet"]) == 2


def test_study_plots():
    from semidamp.studies import optimize, sweep

    one = sweep({"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25},
                 "sweep": {"activity.phase_deg": [0, 120, 240]}})
    two = sweep({"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.2},
                 "sweep": {"activity.phase_deg": [0, 90, 180], "activity.amplitude": [0.1, 0.2]}})
    best = optimize({"design": {"kind": "multiharmonic", "orders": [2], "bound": 0.3},
                     "objective": {"minimize": "amplitude", "orders": [3]}, "method": {"starts": 1}})
    for fig in (plotting.sweep_argand(one), plotting.sweep_heatmap(two, 3), plotting.optimization_history(best),
                plotting.schedule(best)):
        assert isinstance(fig, Figure) and fig.axes
    with pytest.raises(ValueError, match="one-dimensional"):
        plotting.sweep_argand(two)
