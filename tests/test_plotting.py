"""The paper's figures as a reader sees them: what is drawn, labelled and keyed."""

import itertools

import numpy as np
import pytest
from matplotlib.text import Text

from semidamp import paper, plotting


@pytest.fixture(scope="module")
def figures():
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        study = paper.compute(workers=2)
    return {f.number: (f, plotting.paper_figure(f)) for f in study.figures}


def _labels(ax):
    renderer = plotting._renderer(ax.figure)
    out = []
    for t in ax.texts:
        if t.get_text():
            if hasattr(t, "update_positions"):
                t.update_positions(renderer)
            out.append((t.get_text(), Text.get_window_extent(t, renderer), t))
    return out


def _no_two_overlap(boxes):
    for a, b in itertools.combinations(boxes, 2):
        assert plotting._overlap(a, b) == 0.0


def test_fig10_draws_no_numerical_zero_and_no_label_overlaps(figures):
    data, fig = figures[10]
    ax = fig.axes[0]
    labels = _labels(ax)
    bold = [name for name, _, t in labels if t.get_fontweight() == "bold"]
    assert sorted(bold) == ["1R", "3R", "5R", "7R"]  # the passive case's even harmonics are zero
    assert len(labels) == 4 + 8
    arrows = [t for t in ax.texts if t.get_text() == "" and t.arrow_patch is not None]
    assert len(arrows) == 12
    _no_two_overlap([box for _, box, _ in labels])
    # the equal-aspect axes fill the figure: no blank band above them
    box = ax.get_position()
    assert box.height > 0.7 and box.width > 0.7


def test_fig13_marks_the_start_and_direction_and_keeps_labels_off_the_curves(figures):
    data, fig = figures[13]
    assert len(fig.axes) == 2
    for ax, convention in zip(fig.axes, ("shift", "eq30"), strict=True):
        labels = _labels(ax)
        assert sorted(name for name, _, _ in labels) == [f"{k}R" for k in range(2, 9)]
        _no_two_overlap([box for _, box, _ in labels])
        to_display = ax.transData.transform
        for line in ax.get_lines():
            if not (line.get_gid() or "").endswith("R"):
                continue
            vertices = plotting._dense(to_display(np.column_stack(line.get_data())))
            for _, box, _ in labels:
                inside = (vertices[:, 0] > box.x0) & (vertices[:, 0] < box.x1) & (vertices[:, 1] > box.y0) & (
                    vertices[:, 1] < box.y1)
                assert not inside.any()
            first = line.get_xydata()[0]
            markers = [m for m in ax.get_lines() if m.get_marker() == "o" and len(m.get_xdata()) == 1]
            assert any(np.allclose(m.get_xydata()[0], first) for m in markers)
            closes = np.allclose(line.get_xydata()[0], line.get_xydata()[-1])
            assert closes == (convention == "shift")
        direction_arrows = [t for t in ax.texts if t.get_text() == "" and t.arrow_patch is not None]
        assert len(direction_arrows) == 7
        assert "phi_X = 0" in ax.get_legend().get_texts()[0].get_text().replace("\\", "")


def test_fig8_displacement_in_mm_and_work_per_cycle_on_the_plot(figures):
    data, fig = figures[8]
    left = fig.axes[0]
    assert "[mm]" in left.get_xlabel()
    assert left.get_xlim()[1] == pytest.approx(10.0, rel=0.1)
    text = " ".join(t.get_text() for t in left.texts)
    for result in data.results.values():
        assert f"{result.work_per_cycle:.1f} J" in text


def test_fig7_legend_is_off_the_curves_and_states_the_scale_factors(figures):
    data, fig = figures[7]
    ax = fig.axes[0]
    renderer = plotting._renderer(fig)
    legend = ax.get_legend()
    assert legend.get_window_extent(renderer).y1 <= ax.get_window_extent(renderer).y0
    entries = [t.get_text() for t in legend.get_texts()]
    assert sum("dot y_P" in e for e in entries) == 1  # the same velocity in both cases: drawn once
    assert all("times" in e for e in entries if "dot y_P" in e or "x_V" in e)
    factors = [float(e.split("times")[1].strip().strip("$ ")) for e in entries if "dot y_P" in e]
    grids = [r.grid(721) for r in data.results.values()]
    force_max = max(np.max(np.abs(g["force"])) for g in grids)
    assert factors[0] == pytest.approx(force_max / np.max(np.abs(grids[0]["velocity"])), rel=1e-3)


def test_figs11_12_carry_a_key_of_their_line_styles(figures):
    for number in (11, 12):
        _, fig = figures[number]
        assert len(fig.legends) == 1
        entries = [t.get_text() for t in fig.legends[0].get_texts()]
        assert len(entries) == 4 and "passive reference" in entries[0]
        styles = [h.get_linestyle() for h in fig.legends[0].legend_handles]
        assert styles == ["-", "-", ":", "--"]


def test_fig9_marks_points_a_to_d_and_states_the_sign_convention(figures):
    data, fig = figures[9]
    top = fig.axes[0]
    assert sorted(t.get_text() for t in top.texts) == ["A", "B", "C", "D"]
    assert "Q_\\beta + Q_V + Q_P = 0" in top.get_title()
    assert "Q_beta + Q_V + Q_P = 0" in data.description


def test_place_labels_avoids_each_other_and_the_points():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 4))
    ax = fig.add_subplot()
    ax.set(xlim=(-1, 1), ylim=(-1, 1))
    anchors = [(0.0, 0.0), (0.01, 0.0), (0.0, 0.01), (0.02, 0.02)]
    notes = plotting.place_labels(ax, anchors, ["one", "two", "three", "four"])
    renderer = plotting._renderer(fig)
    boxes = [Text.get_window_extent(n, renderer) for n in notes]
    _no_two_overlap(boxes)
    for i, box in enumerate(boxes):
        for j, anchor in enumerate(anchors):
            if i != j:
                assert not box.contains(*ax.transData.transform(anchor))
