"""Parameter sweeps to labelled data: an xarray Dataset, written to NetCDF, that survives a kill.

A study holds a base case (the case-file tables, or ``base = "case.toml"``) and a
``[sweep]`` table mapping dotted case keys to a list of values or ``{start, stop, num}``.
The grid is the product of the axes (``mode = "zip"`` pairs them instead). Points are
solved in chunks of fixed index ranges; each finished chunk is checkpointed next to the
output, so a run killed at any moment and started again recomputes nothing that was
finished and writes the same file. A point that fails is recorded with its reason.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semidamp.api import progress_bar
from semidamp.cases import SCHEMA, CaseFamily, load_case, read_source, read_toml, with_dotted_values
from semidamp.errors import ConvergenceError, InputError, suggest

MODES = ("product", "zip")
SCALARS = ("peak_force", "max_force", "min_force", "work_per_cycle", "residual")
UNITS = {"peak_force": "N", "max_force": "N", "min_force": "N", "work_per_cycle": "J", "force_cos": "N",
         "force_sin": "N", "force_amplitude": "N", "force_phase_deg": "deg", "residual": "1"}


@dataclass(frozen=True)
class Axis:
    """One swept case key and its values."""

    key: str
    values: tuple


@dataclass(frozen=True)
class Study:
    """A base case (mapping) and the axes swept over it."""

    base: dict
    axes: tuple[Axis, ...]
    mode: str = "product"
    chunk: int = 64

    @property
    def shape(self) -> tuple[int, ...]:
        if self.mode == "zip":
            return (len(self.axes[0].values),)
        return tuple(len(a.values) for a in self.axes)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def point(self, index: int) -> dict[str, Any]:
        """The dotted-key changes of point ``index`` (row-major over the grid)."""
        if self.mode == "zip":
            return {a.key: a.values[index] for a in self.axes}
        position = np.unravel_index(index, self.shape)
        return {a.key: a.values[i] for a, i in zip(self.axes, position, strict=True)}

    def mapping(self, index: int) -> dict:
        """The whole case mapping of point ``index``."""
        return with_dotted_values(self.base, self.point(index))

    def fingerprint(self) -> str:
        text = json.dumps({"base": self.base, "axes": [(a.key, list(a.values)) for a in self.axes],
                           "mode": self.mode, "chunk": self.chunk}, sort_keys=True, default=float)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _axis(key: str, spec: Any) -> Axis:
    table, _, name = key.partition(".")
    if table not in SCHEMA or name not in SCHEMA[table]:
        valid = [f"{t}.{k}" for t, keys in SCHEMA.items() for k in keys]
        raise InputError(f"sweep key '{key}' is not a case key{suggest(key, valid)}; use a dotted key "
                         "such as 'activity.phase_deg'.")
    if isinstance(spec, Mapping):
        unknown = set(spec) - {"start", "stop", "num"}
        if unknown or not {"start", "stop", "num"} <= set(spec):
            raise InputError(f"sweep.'{key}' must be a list of values or {{start, stop, num}}, got {dict(spec)}.")
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise InputError(f"sweep.'{key}'.num = {num!r} must be an integer >= 1.")
        values = tuple(float(v) for v in np.linspace(float(spec["start"]), float(spec["stop"]), num))
    elif isinstance(spec, list) and spec:
        values = tuple(spec)
    else:
        raise InputError(f"sweep.'{key}' must be a non-empty list of values or {{start, stop, num}}.")
    return Axis(key, values)


def load_study(source: str | Path | Mapping[str, Any]) -> Study:
    """A study from a TOML path or a mapping: case tables (or ``base``) plus ``[sweep]``."""
    mapping, base_dir = read_source(source, "study file")
    table = dict(mapping.pop("sweep", {}) or {})
    if not table:
        raise InputError("a study needs a [sweep] table of dotted case keys.")
    mode = table.pop("mode", "product")
    chunk = table.pop("chunk", 64)
    if mode not in MODES:
        raise InputError(f"sweep.mode = '{mode}' is unknown; allowed: {', '.join(MODES)}.")
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise InputError(f"sweep.chunk = {chunk!r} must be an integer >= 1.")
    base_file = mapping.pop("base", None)
    if base_file is not None:
        if mapping:
            raise InputError("give the base case as base = 'case.toml' or as tables, not both.")
        path = Path(base_file)
        path = path if path.is_absolute() or base_dir is None else base_dir / path
        mapping = read_toml(path, "base case")
    load_case(mapping)  # the base case itself must be valid
    axes = tuple(_axis(key, spec) for key, spec in table.items())
    if mode == "zip" and len({len(a.values) for a in axes}) > 1:
        raise InputError("sweep.mode = 'zip' needs axes of equal length, got "
                         + ", ".join(f"{a.key}: {len(a.values)}" for a in axes) + ".")
    return Study(mapping, axes, mode, chunk)


# ----------------------------------------------------------------------------- computing
def _failed(orders: int, exc: Exception) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    nan = np.full(orders + 1, np.nan)
    return np.full(len(SCALARS) + 3, np.nan), nan, nan.copy(), f"failed: {exc}"


def _solve_points(study: Study, indices: Sequence[int], orders: int, solver, workers: int | None = None,
                  on_row=None) -> list:
    """(scalars, cos, sin, message) of each point; a failure gives NaNs and its reason. The
    points' cases are solved as one batch (:mod:`semidamp.solvers.batch`): in blocks of one
    compiled call, as each would be solved on its own, built as the batch goes (members of
    one :class:`~semidamp.cases.CaseFamily`). ``on_row(k, row)`` is told of each row as it
    is ready."""
    from semidamp.solvers.batch import solve_batch

    rows: list = [None] * len(indices)
    where: list[int] = []  # the batch's item j is point k = where[j]

    def ready(k: int, row) -> None:
        rows[k] = row
        if on_row is not None:
            on_row(k, row)

    family = CaseFamily(study.base)  # validated and built once; each point checks and builds what it changes

    def items():
        for k, index in enumerate(indices):
            try:
                case = family.case(study.point(index))
            except InputError as exc:
                ready(k, _failed(orders, exc))
                continue
            where.append(k)
            yield case.model(), solver or case.solver

    def done(j: int, solution) -> None:
        if isinstance(solution, InputError | ConvergenceError):
            ready(where[j], _failed(orders, solution))
            return
        if isinstance(solution, Exception):
            raise solution
        s = solution.summary(orders)
        r = s.solver
        scalars = [s.peak_force, s.max_force, s.min_force, s.work_per_cycle, r.residual, r.iterations, r.nfev, 1.0]
        ready(where[j], (np.array(scalars, dtype=float), s.harmonics.cos, s.harmonics.sin, "ok"))

    solve_batch(items(), workers or os.cpu_count() or 1, done, _Rows(orders, ready, where))
    return rows


class _Rows:
    """A sweep's rows of the points a batch summarizes together (:class:`~semidamp.solvers.batch.SummaryRows`)."""

    def __init__(self, orders: int, ready, where: list[int]) -> None:
        self.orders, self.ready, self.where = orders, ready, where

    def add(self, rows) -> None:
        s = rows.summaries
        scalars = np.column_stack([s.peak_force, s.max_force, s.min_force, s.work_per_cycle, rows.residual,
                                   rows.iterations, rows.nfev, np.ones(len(rows.indices))])
        for j, row, cos, sin in zip(rows.indices.tolist(), scalars, s.cos, s.sin, strict=True):
            self.ready(self.where[j], (row, cos, sin, "ok"))


def _arrays(rows: list) -> dict[str, np.ndarray]:
    return {"scalars": np.array([r[0] for r in rows]), "cos": np.array([r[1] for r in rows]),
            "sin": np.array([r[2] for r in rows]), "message": np.array([r[3] for r in rows])}


def _indices(study: Study, number: int) -> range:
    return range(number * study.chunk, min((number + 1) * study.chunk, study.size))


def compute_chunk(study: Study, number: int, orders: int, solver=None, workers: int = 1) -> dict[str, np.ndarray]:
    """The points of chunk ``number`` (a fixed index range): a pure function, run anywhere. An
    executor's task uses one core (``workers``): the executor runs its tasks side by side."""
    return _arrays(_solve_points(study, _indices(study, number), orders, solver, workers))


def _run_chunks(study: Study, todo: list[int], orders: int, solver, workers, executor):
    """Yield (chunk number, arrays) as chunks finish: local threads, an executor, or Dask."""
    if executor is not None and hasattr(executor, "submit") and hasattr(executor, "gather"):
        from distributed import as_completed  # a Dask client

        futures = {executor.submit(compute_chunk, study, n, orders, solver, pure=False): n for n in todo}
        for future in as_completed(futures):
            yield futures[future], future.result()
        return
    if executor is not None:
        yield from zip(todo, executor.map(lambda n: compute_chunk(study, n, orders, solver), todo), strict=True)
        return
    yield from _run_local(study, todo, orders, solver, workers)


def _run_local(study: Study, todo: list[int], orders: int, solver, workers):
    """Every point of the chunks ``todo`` as one batch on this machine's cores, each chunk
    yielded (and so checkpointed) as soon as its last point is done."""
    import queue
    import threading

    points = [(n, i) for n in todo for i in _indices(study, n)]
    remaining = {n: len(_indices(study, n)) for n in todo}
    rows_of = {n: [None] * len(_indices(study, n)) for n in todo}
    finished: queue.Queue = queue.Queue()

    def on_row(k: int, row) -> None:
        number, index = points[k]
        rows_of[number][index - number * study.chunk] = row
        remaining[number] -= 1
        if remaining[number] == 0:
            finished.put((number, _arrays(rows_of.pop(number))))

    def produce() -> None:
        try:
            _solve_points(study, [i for _, i in points], orders, solver, workers, on_row)
        except BaseException as exc:  # noqa: BLE001 - raised again in the consumer
            finished.put(exc)
            return
        finished.put(None)

    threading.Thread(target=produce, daemon=True).start()
    while (item := finished.get()) is not None:
        if isinstance(item, BaseException):
            raise item
        yield item


def _chunk_file(parts: Path, number: int) -> Path:
    return parts / f"chunk-{number:06d}.npz"


def _atomic_save(path: Path, **arrays) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        np.savez(handle, **arrays)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def sweep(study: Study | Mapping | str | Path, out: str | Path | None = None, workers: int | None = None,
          progress: bool = False, solver=None, executor=None):
    """Solve every point of a study; returns an :class:`xarray.Dataset` (and writes ``out``).

    With ``out``, finished chunks are checkpointed in ``<out>.parts/`` and reused when the
    same study is run again; the NetCDF file appears atomically at the end. ``executor``
    runs the chunks elsewhere: a ``dask.distributed.Client`` (chunks are submitted as
    tasks of ``study.chunk`` points each, so scheduling overhead stays small) or any
    :class:`concurrent.futures.Executor`. Local runs use ``workers`` threads (every core).
    """
    study = study if isinstance(study, Study) else load_study(study)
    orders = load_case(study.base).harmonics
    n_chunks = math.ceil(study.size / study.chunk)
    parts = None
    done: dict[int, dict[str, np.ndarray]] = {}
    if out is not None:
        out = Path(out)
        parts = out.with_name(out.name + ".parts")
        parts.mkdir(parents=True, exist_ok=True)
        stamp = parts / "study.json"
        if stamp.exists() and json.loads(stamp.read_text()).get("fingerprint") != study.fingerprint():
            raise InputError(f"'{parts}' holds checkpoints of another study; remove it or choose another --out.")
        stamp.write_text(json.dumps({"fingerprint": study.fingerprint()}))
        for number in range(n_chunks):
            path = _chunk_file(parts, number)
            if path.exists():
                with np.load(path) as data:
                    done[number] = {k: data[k] for k in data.files}

    todo = [n for n in range(n_chunks) if n not in done]
    resumed = int(sum(len(d["message"]) for d in done.values()))
    bar = progress_bar(study.size, progress, unit="point")
    bar.update(resumed)
    try:
        for number, arrays in _run_chunks(study, todo, orders, solver, workers, executor):
            if parts is not None:  # the driver checkpoints, wherever the chunk ran
                _atomic_save(_chunk_file(parts, number), **arrays)
            done[number] = arrays
            bar.update(len(arrays["message"]))
    finally:
        bar.close()
    dataset = _dataset(study, orders, [done[n] for n in range(n_chunks)])
    dataset.attrs["resumed_points"] = resumed
    if out is not None:
        write_netcdf(dataset, out)
        for path in parts.iterdir():
            path.unlink()
        parts.rmdir()
    return dataset


def write_netcdf(dataset, out: Path) -> None:
    """Write an xarray Dataset as NetCDF next to ``out`` and rename it into place (never a
    half-written file)."""
    out = Path(out)
    tmp = out.with_name(f".{out.name}.tmp")
    try:
        dataset.to_netcdf(str(tmp), engine="scipy")
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _dataset(study: Study, orders: int, chunks: list[dict[str, np.ndarray]]):
    import xarray as xr

    scalars = np.concatenate([c["scalars"] for c in chunks])
    cos = np.concatenate([c["cos"] for c in chunks])
    sin = np.concatenate([c["sin"] for c in chunks])
    messages = np.concatenate([c["message"] for c in chunks]).astype(str)
    shape = study.shape
    if study.mode == "zip":
        dims = ("point",)
        coords = {a.key: ("point", np.asarray(a.values)) for a in study.axes}
    else:
        dims = tuple(a.key for a in study.axes)
        coords = {a.key: np.asarray(a.values) for a in study.axes}
    coords["order"] = np.arange(orders + 1)
    grid = dims + ("order",)
    data = {name: (dims, scalars[:, i].reshape(shape)) for i, name in enumerate(SCALARS)}
    data["iterations"] = (dims, scalars[:, 5].reshape(shape))
    data["nfev"] = (dims, scalars[:, 6].reshape(shape))
    data["converged"] = (dims, np.nan_to_num(scalars[:, 7]).astype(np.int8).reshape(shape))
    data["message"] = (dims, messages.reshape(shape))
    data["force_cos"] = (grid, cos.reshape(shape + (orders + 1,)))
    data["force_sin"] = (grid, sin.reshape(shape + (orders + 1,)))
    data["force_amplitude"] = (grid, np.hypot(cos, sin).reshape(shape + (orders + 1,)))
    data["force_phase_deg"] = (grid, np.degrees(np.arctan2(sin, cos)).reshape(shape + (orders + 1,)))
    ds = xr.Dataset(data, coords=coords)
    for name, unit in UNITS.items():
        ds[name].attrs["units"] = unit
    ds["converged"].attrs["description"] = "1 where the point converged, 0 where it failed (see message)"
    ds["force_cos"].attrs["description"] = "F_C,k of F_D = F_0 + sum_k [F_C,k cos k psi + F_S,k sin k psi]"
    ds.attrs.update({"title": "semidamp sweep", "base_case": json.dumps(study.base), "sweep_mode": study.mode,
                     "swept_keys": json.dumps([a.key for a in study.axes]), "failed_points": int(np.sum(
                         ds["converged"].values == 0))})
    return ds


def to_long_table(dataset) -> list[list]:
    """The dataset as rows of a long table: swept keys, order, then every quantity."""
    frame = dataset.drop_vars("message").to_dataframe().reset_index()
    return [list(frame.columns)] + frame.values.tolist()
