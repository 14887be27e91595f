import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

import semidamp as sd
from semidamp.cli import main
from semidamp.studies import load_study, sweep

BASE = {"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25}}


def test_product_sweep_equals_point_by_point_solves(tmp_path):
    study = dict(BASE, sweep={"activity.phase_deg": {"start": 0, "stop": 240, "num": 3},
                              "activity.amplitude": [0.1, 0.3], "chunk": 4})
    ds = sweep(study, tmp_path / "r.nc")
    assert ds["peak_force"].dims == ("activity.phase_deg", "activity.amplitude")
    assert ds["force_cos"].dims == ("activity.phase_deg", "activity.amplitude", "order")
    for phase in (0.0, 120.0, 240.0):
        for amplitude in (0.1, 0.3):
            r = sd.solve({"activity": {"kind": "harmonic", "order": 3, "amplitude": amplitude, "phase_deg": phase}})
            point = ds.sel({"activity.phase_deg": phase, "activity.amplitude": amplitude})
            assert float(point["peak_force"]) == r.peak_force
            assert np.array_equal(point["force_sin"].values, r.harmonics.sin)
    on_disk = xr.open_dataset(tmp_path / "r.nc", engine="scipy")
    assert on_disk["work_per_cycle"].attrs["units"] == "J" and "activity" in on_disk.attrs["base_case"]
    assert np.array_equal(on_disk["force_amplitude"].values, ds["force_amplitude"].values)
    assert not (tmp_path / "r.nc.parts").exists()


def test_zip_mode_pairs_the_axes():
    ds = sweep(dict(BASE, sweep={"activity.phase_deg": [0, 90], "activity.amplitude": [0.1, 0.2], "mode": "zip"}))
    assert ds["peak_force"].dims == ("point",)
    assert list(ds["activity.amplitude"].values) == [0.1, 0.2]


def test_a_failing_point_is_recorded_and_the_exit_status_says_so(tmp_path, capsys):
    (tmp_path / "s.toml").write_text('[activity]\nkind = "harmonic"\norder = 2\namplitude = 0.3\n'
                                     '[sweep]\n"activity.amplitude" = [0.3, 1.4]\n')
    code = main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "r.nc"), "--csv",
                 str(tmp_path / "r.csv"), "--quiet"])
    assert code == 3
    ds = xr.open_dataset(tmp_path / "r.nc", engine="scipy")
    assert list(ds["converged"].values) == [1, 0]
    assert "non-positive" in str(ds["message"].values[1]) and np.isnan(ds["peak_force"].values[1])
    assert "1 failed" in capsys.readouterr().out
    assert (tmp_path / "r.csv").read_text().count("\n") == 1 + 2 * 9


@pytest.mark.parametrize(("mapping", "message"), [
    ({"sweep": {"activity.phaze_deg": [1]}}, "did you mean 'activity.phase_deg'"),
    ({"sweep": {"activity.phase_deg": {"start": 0, "stop": 1}}}, "start, stop, num"),
    ({"sweep": {"activity.phase_deg": [1, 2], "activity.amplitude": [0.1], "mode": "zip"}}, "equal length"),
    ({}, r"\[sweep\]"),
])
def test_bad_studies_are_input_errors(mapping, message):
    with pytest.raises(sd.InputError, match=message):
        load_study(dict(BASE, **mapping))


def test_killed_sweep_resumes_without_recomputing_and_gives_the_same_file(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text('[activity]\nkind = "harmonic"\norder = 3\namplitude = 0.25\n[solver]\nmethod = "shooting"\n'
                     'rtol = 1e-7\ntolerance = 1e-7\n[sweep]\n'
                     '"activity.phase_deg" = {start = 0, stop = 330, num = 12}\nchunk = 2\n')
    out = tmp_path / "r.nc"
    command = [sys.executable, "-m", "semidamp.cli", "sweep", str(study), "--out", str(out), "--quiet",
               "--workers", "1"]
    proc = subprocess.Popen(command)
    parts = tmp_path / "r.nc.parts"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(parts.glob("chunk-*.npz"))) < 2:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = sorted(p.name for p in parts.glob("chunk-*.npz"))
    assert 2 <= len(finished) < 6 and not out.exists()
    rerun = subprocess.run(command, capture_output=True, text=True)
    assert rerun.returncode == 0
    # every chunk finished before the kill is reused, not recomputed
    assert f"resumed {2 * len(finished)} of 12 points" in rerun.stdout
    resumed = xr.open_dataset(out, engine="scipy").load()
    fresh = sweep(study)
    assert np.array_equal(resumed["force_cos"].values, fresh["force_cos"].values)
    assert np.array_equal(resumed["peak_force"].values, fresh["peak_force"].values)
    assert not parts.exists()  # checkpoints removed once the file is in place


def test_a_dask_local_cluster_gives_the_local_result(tmp_path):
    from distributed import Client, LocalCluster

    study = dict(BASE, sweep={"activity.phase_deg": {"start": 0, "stop": 330, "num": 12}, "chunk": 3})
    local = sweep(study)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        remote = sweep(study, tmp_path / "r.nc", executor=client)
        address = cluster.scheduler_address
        (tmp_path / "s.toml").write_text('[activity]\nkind = "harmonic"\norder = 3\namplitude = 0.25\n[sweep]\n'
                                         '"activity.phase_deg" = {start = 0, stop = 330, num = 12}\nchunk = 3\n')
        assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "cli.nc"), "--scheduler", address,
                     "--quiet"]) == 0
    for name in ("force_cos", "force_sin", "peak_force", "work_per_cycle", "converged"):
        assert np.array_equal(remote[name].values, local[name].values)
    assert np.array_equal(xr.open_dataset(tmp_path / "cli.nc", engine="scipy")["force_cos"].values,
                          local["force_cos"].values)


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "s.toml").write_text('[sweep]\n"activity.amplitude" = [0.1]\n[activity]\nkind = "harmonic"\n'
                                     'order = 1\namplitude = 0.1\n')
    code = main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "r.nc"), "--scheduler",
                 "tcp://127.0.0.1:9", "--quiet"])
    assert code == 2 and "cannot reach a Dask scheduler" in capsys.readouterr().err
