"""The explorer: its computing part, its page's logic on a Bokeh document, and the page in a
real headless browser (Chromium through Playwright)."""

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
from bokeh.document import Document

import semidamp as sd
from semidamp.cases import load_case
from semidamp.cli import main
from semidamp.errors import InputError
from semidamp.explore import FAMILIES, Controls, Explorer, case_mapping, case_text, controls_from_case, evaluate

ROTOR = {"rotor": {"blades": 4}}


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_family_is_a_case_that_solves_as_semidamp_solve_does(family):
    controls = controls_from_case({})
    controls.family = family
    controls.amplitude, controls.order = 0.3, 2
    controls.cos[2], controls.sin[0] = 0.1, -0.05
    controls.points[3] = 0.4
    mapping = case_mapping({}, controls)
    view = evaluate(mapping)
    direct = sd.solve(load_case(mapping)).summary
    assert view.peak_force == direct.peak_force and view.work_per_cycle == direct.work_per_cycle
    assert mapping["activity"]["kind"] == {"passive": "constant"}.get(family, family)


def test_the_controls_start_from_the_base_case():
    c = controls_from_case({"valve": {"opening": 0.0025}, "fluid": {"bulk_modulus": 1e9},
                            "excitation": {"amplitude": 0.012, "frequency": 4.0}})
    assert c.opening_mm == pytest.approx(2.5) and c.compressibility == pytest.approx(1.0)
    assert c.stroke_mm == pytest.approx(12.0) and c.frequency_hz == 4.0 and c.family == "passive"
    assert c.air_percent is None and c.lag_cos is None
    two = controls_from_case({"damper": {"model": "two-chamber"}, "fluid": {"air_fraction": 0.01}})
    assert two.air_percent == pytest.approx(1.0)


def test_the_exported_case_file_reproduces_the_page_s_solution(tmp_path):
    controls = Controls(family="harmonic", order=3, amplitude=0.25, phase_deg=40.0, opening_mm=1.9,
                        compressibility=1.39, stroke_mm=10.0, frequency_hz=3.0)
    mapping = case_mapping({}, controls)
    view = evaluate(mapping)
    path = tmp_path / "case.toml"
    path.write_text(case_text(view.result.case.mapping))
    again = sd.solve(load_case(path)).summary
    assert again.peak_force == view.peak_force and again.work_per_cycle == view.work_per_cycle


def test_a_rotor_case_has_lag_moment_controls_hub_force_and_lag_damping(tmp_path):
    controls = controls_from_case(ROTOR)
    assert controls.lag_cos is not None and controls.stroke_mm is None
    controls.lag_cos[1] += 500.0
    mapping = case_mapping(ROTOR, controls)
    view = evaluate(mapping)
    rotor = sd.solve_rotor(load_case(mapping))
    assert view.lag_damping_ratio == rotor.lag_mode.damping_ratio
    assert view.hub["order"] == 4 and view.hub == next(h for h in rotor.hub_forces if h["order"] == 4)
    path = tmp_path / "rotor.toml"
    path.write_text(case_text(view.result.case.mapping))
    assert tomllib.loads(path.read_text())["rotor"]["lag_moment"]["cos"][1] == controls.lag_cos[1]
    assert sd.solve_rotor(load_case(path)).damper.peak_force == view.peak_force


def test_an_unknown_family_is_refused():
    with pytest.raises(InputError, match="schedule family 'wobble' is unknown; allowed: passive"):
        case_mapping({}, Controls(family="wobble"))


def test_the_page_keeps_the_last_good_plots_and_says_why_a_solve_failed():
    page = Explorer(Document(), {})
    passive = page.view.peak_force
    page.changed("family", "harmonic")
    page.changed("amplitude", 0.3)
    good = page.view.peak_force
    assert good != passive and not page.error.visible
    shown = dict(page.curve.data)
    page.changed("amplitude", 1.2)  # the opening 1 + 1.2 cos(3 psi) goes through zero
    assert page.error.visible and "non-positive" in page.error.text
    assert page.view.peak_force == good and np.array_equal(page.curve.data["force"], shown["force"])
    page.changed("amplitude", 0.2)
    assert not page.error.visible and page.view.peak_force not in (good, passive)
    page.reset()
    assert page.view.peak_force == passive and page.controls.family == "passive"
    assert page.widgets["amplitude"].value == 0.0 and not page.panels["harmonic"].visible


def test_the_page_s_exports_are_a_case_file_and_figures():
    page = Explorer(Document(), {})
    page.changed("family", "multiharmonic")
    page.changed("cos2", 0.2)
    for what, start in (("case", b"# written by semidamp explore"), ("png", b"\x89PNG"), ("svg", b"<?xml")):
        page.export(what)
        import base64

        content = base64.b64decode(page.download.data["content"][0])
        assert content.startswith(start), what
    case = load_case(tomllib.loads(case_text(page.view.result.case.mapping)))
    assert case.valve.activity.cos[1] == 0.2


# ---- the page in a real browser ---------------------------------------------------------------

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def browser():
    if CHROMIUM is None:
        pytest.skip("no Chromium on this machine: install the Debian package chromium (.ci/run does) to run the "
                    "browser test")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield chromium
        chromium.close()


@pytest.fixture
def server(tmp_path):
    """`semidamp explore` as a user starts it, on a free port, stopped with Ctrl-C (SIGINT)."""
    def start(case=None):
        port = _free_port()
        argv = [sys.executable, "-m", "semidamp.cli", "explore", "--no-browser", "--port", str(port)]
        if case is not None:
            argv.insert(4, str(case))
        process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                   env=dict(os.environ, PYTHONUNBUFFERED="1"))
        line = process.stdout.readline()
        assert f"serving http://127.0.0.1:{port}/" in line, line + process.stdout.read()
        started.append(process)
        return f"http://127.0.0.1:{port}/"

    started: list = []
    yield start
    for process in started:
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=20)
        assert process.returncode == 0 and "stopped" in out and "Traceback" not in out, out


def test_ctrl_c_stops_the_server_started_with_sigint_ignored():
    """A shell starts a background job with SIGINT ignored, and Python then installs no
    KeyboardInterrupt handler: the server ran on after the signal (measured: the browser tests'
    servers, from a test run started in the background, outlived their fixture's SIGINT)."""
    port = _free_port()
    process = subprocess.Popen([sys.executable, "-m", "semidamp.cli", "explore", "--no-browser", "--port", str(port)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               env=dict(os.environ, PYTHONUNBUFFERED="1"),
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        assert "serving" in process.stdout.readline()
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0 and "stopped" in out, out


LATENCY_PROBE = """(numbers) => {
    window.__latencies = []; window.__pressed = 0;
    document.addEventListener("keydown", () => { window.__pressed = performance.now(); }, true);
    new MutationObserver(() => {
        const pressed = window.__pressed;
        if (!pressed) { return; }
        window.__pressed = 0;
        requestAnimationFrame(() => window.__latencies.push(performance.now() - pressed));
    }).observe(numbers.getRootNode(), {subtree: true, childList: true, characterData: true});
}"""


def _number(page, quantity: str) -> str:
    return page.locator(f".sd-numbers [data-quantity={quantity}]").inner_text()


def _wait_change(page, quantity: str, before: str, timeout: float = 20.0) -> float:
    """Seconds until the page's number changes from ``before`` (polled every 2 ms; Bokeh's
    widgets live in nested shadow roots, which Playwright's locators pierce)."""
    start = time.perf_counter()
    while _number(page, quantity) == before:
        if time.perf_counter() - start > timeout:
            raise AssertionError(f"{quantity} still shows {before} after {timeout} s")
        page.wait_for_timeout(2)
    return time.perf_counter() - start


def test_the_page_in_a_browser_follows_a_slider_and_exports_what_solve_reproduces(browser, server, tmp_path,
                                                                                   capsys):
    url = server()
    page = browser.new_page(viewport={"width": 1500, "height": 1100}, accept_downloads=True)
    page.goto(url)
    page.wait_for_selector(".sd-numbers [data-quantity=peak_force]", timeout=30000)
    passive = _number(page, "peak_force")
    page.locator(".sd-family select").select_option(label=FAMILIES["harmonic"])
    handle = page.locator(".sd-amplitude .noUi-handle")
    handle.wait_for(state="visible")
    # latency, measured in the page: from the key press to the first frame painted after the numbers
    # changed (they are the last of a redraw's changes, after the curves, bars and Argand points)
    numbers = page.locator(".sd-numbers [data-quantity=peak_force]").element_handle()
    page.evaluate(LATENCY_PROBE, numbers)
    for key in ("PageUp",) * 3 + ("PageDown", "PageUp") * 8 + ("PageDown",):  # a page is 0.1 of X_V
        before = _number(page, "peak_force")
        handle.press(key)
        _wait_change(page, "peak_force", before)
        page.wait_for_timeout(50)
    latencies = page.evaluate("window.__latencies")
    amplitude = float(handle.get_attribute("aria-valuenow"))
    assert amplitude > 0.0
    page.wait_for_timeout(300)
    shown_peak, shown_work = _number(page, "peak_force"), _number(page, "work_per_cycle")
    assert shown_peak != passive
    with page.expect_download() as download:
        page.locator(".sd-export_case button").click()
    path = tmp_path / "exported.toml"
    download.value.save_as(path)
    assert load_case(path).valve.activity.amplitude == pytest.approx(amplitude)
    assert main(["solve", str(path), "--json"]) == 0
    solved = json.loads(capsys.readouterr().out)
    assert f"{solved['peak_force']:.6g}" == shown_peak and f"{solved['work_per_cycle']:.6g}" == shown_work
    for button, magic in (("export_png", b"\x89PNG"), ("export_svg", b"<?xml")):
        with page.expect_download() as download:
            page.locator(f".sd-{button} button").click()
        figure = tmp_path / download.value.suggested_filename
        download.value.save_as(figure)
        assert figure.read_bytes().startswith(magic)
    # a bad value: the opening driven through zero; the page says so and keeps the last plots
    handle.press("End")  # X_V = 1.5
    page.wait_for_selector(".sd-error >> text=non-positive", timeout=20000)
    assert _number(page, "peak_force") == shown_peak
    before = _number(page, "peak_force")
    handle.press("Home")  # back to X_V = 0: the server still answers
    _wait_change(page, "peak_force", before)
    assert _number(page, "peak_force") == passive
    assert not page.locator(".sd-error").is_visible()
    page.screenshot(path=str(tmp_path / "explore.png"), full_page=True)
    assert len(latencies) == 20
    with capsys.disabled():  # reported, not asserted: the page's speed depends on the browser's machine
        print(f"\nsemidamp explore latency, key press to the repainted page: median {np.median(latencies):.0f} ms, "
              f"90th percentile {np.percentile(latencies, 90):.0f} ms over {len(latencies)} changes")


def test_a_rotor_case_in_the_browser_shows_hub_force_and_lag_damping(browser, server, tmp_path, capsys):
    case = tmp_path / "rotor.toml"
    case.write_text("[rotor]\nblades = 4\n")
    url = server(case)
    page = browser.new_page(viewport={"width": 1500, "height": 1100})
    page.goto(url)
    page.wait_for_selector(".sd-numbers [data-quantity=lag_damping_ratio]", timeout=30000)
    assert main(["rotor", str(case), "--json"]) in (0, 1)
    rotor = json.loads(capsys.readouterr().out)
    assert _number(page, "lag_damping_ratio") == f"{100 * rotor['lag_damping_ratio']:.4g}"
    hub = next(h for h in rotor["hub_forces"] if h["order"] == 4)
    amplitude = math.hypot(math.hypot(hub["H_cos"], hub["H_sin"]), math.hypot(hub["Y_cos"], hub["Y_sin"]))
    assert _number(page, "hub_force") == f"{amplitude:.6g}"
    before = _number(page, "hub_force")
    page.locator(".sd-lag_cos2 .noUi-handle").press("PageUp")  # the 2R lag moment, one page up
    _wait_change(page, "hub_force", before)


def test_a_bad_case_file_stops_explore_before_it_serves(tmp_path, capsys):
    case = tmp_path / "bad.toml"
    case.write_text("[valve]\nopening = -1.0\n")
    assert main(["explore", str(case), "--no-browser", "--port", str(_free_port())]) == 2
    assert "valve.opening" in capsys.readouterr().err


def test_a_case_s_own_schedule_is_where_the_page_starts_and_reset_goes_passive():
    base = {"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": 90.0}}
    page = Explorer(Document(), base)
    assert page.controls.family == "harmonic" and page.widgets["amplitude"].value == 0.25
    assert page.view.peak_force == sd.solve(load_case(base)).summary.peak_force
    page.reset()
    assert page.controls.family == "passive" and page.view.peak_force == page.passive.peak_force
    multi = controls_from_case({"activity": {"kind": "multiharmonic", "cos": [0.0, 0.1], "sin": [0.05]}},
                               schedule=True)
    assert multi.family == "multiharmonic" and multi.cos[:2] == [0.0, 0.1] and multi.sin[0] == 0.05


def test_a_schedule_the_page_cannot_show_is_said_and_the_page_starts_passive():
    base = {"activity": {"kind": "multiharmonic", "form": "absolute", "mean": 1.0, "cos": [0.1]}}
    page = Explorer(Document(), base)
    assert page.controls.family == "passive" and "activity.kind = 'multiharmonic'" in page.controls.note
    assert page.view.peak_force == page.passive.peak_force
