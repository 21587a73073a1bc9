"""File writers (JSON, CSV, NPZ, PNG), every one atomic (:mod:`sbr_codegen.atomic`).

JSON is strict: ``allow_nan=False`` everywhere, so a NaN or an infinity that reached a
result is an error here, never an ``NaN``/``Infinity`` token that most JSON readers reject.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from sbr_codegen import atomic
from sbr_codegen.runtime.manifest import STATE_NAMES
from sbr_codegen.runtime.sim import Run


def _plain(o):
    if isinstance(o, np.ndarray | np.generic):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON serializable")


def to_json(obj) -> str:
    """Strict JSON text (NumPy arrays and scalars as lists and numbers)."""
    return json.dumps(obj, indent=1, allow_nan=False, default=_plain) + "\n"


def write_json(path: Path, obj) -> None:
    atomic.write_text(path, to_json(obj))


#: PNG at zlib level 1: the same pixels, about 40 % less encoding time than matplotlib's
#: default (level 6; 30 against 48 ms for a case figure), files about 18 % larger.
PNG = {"compress_level": 1}


def save_figure(fig: Figure, path: Path) -> None:
    """A figure as PNG."""
    atomic.write_with(path, lambda p: fig.savefig(p, dpi=110, format="png", pil_kwargs=PNG))


def write_timeseries(runs: dict[str, Run], out: Path, *, with_csv: bool = False,
                     compress: bool = False) -> None:
    """timeseries.npz (every signal; zlib-compressed if ``compress``; ``<c>_fell_at`` is
    empty for a run that did not fall, so no NaN is written) and, if ``csv``,
    timeseries.csv (one row per sample, both runs; a run that fell leaves its cells empty)."""
    arrays = {f"{c}_{k}": v for c, r in runs.items()
              for k, v in asdict(r).items() if isinstance(v, np.ndarray)}
    arrays.update({f"{c}_fell_at": np.array([] if r.fell_at is None else [r.fell_at])
                   for c, r in runs.items()})
    save = np.savez_compressed if compress else np.savez
    atomic.write_with(out / "timeseries.npz", lambda p: save(p.open("wb"), **arrays))
    if with_csv:
        atomic.write_text(out / "timeseries.csv", timeseries_csv(runs))


CSV_COLUMNS = (*STATE_NAMES, "v_theta", "v_delta", "M_R_hat", "L_r_hat", "delta_d")


def timeseries_csv(runs: dict[str, Run]) -> str:
    """The CSV text: t (%.6f), then per run the CSV_COLUMNS (%.10g), CRLF line ends.

    Formatted in one ``%`` operation per stretch of rows with the same runs still upright
    (C-level formatting, no Python loop over rows)."""
    header = ",".join(["t", *(f"{c}_{n}" for c in runs for n in CSV_COLUMNS)]) + "\r\n"
    t = max((r.t for r in runs.values()), key=len)  # (a run that fell at once has one)
    blocks = {c: np.column_stack([r.x[:len(r.u)], r.u, r.estimate[:len(r.u)], r.ref[:, 3]])
              for c, r in runs.items()}
    chunks, start = [header], 0
    for stop in sorted({len(r.u) for r in runs.values()}):
        if stop == start:
            continue
        live = [c for c in runs if len(runs[c].u) >= stop]
        row = "%.6f" + "".join((",%.10g" if c in live else ",") * len(CSV_COLUMNS)
                               for c in runs) + "\r\n"
        values = np.column_stack([t[start:stop], *(blocks[c][start:stop] for c in live)])
        chunks.append((row * (stop - start)) % tuple(values.ravel().tolist()))
        start = stop
    return "".join(chunks)


def _cell(v) -> str:
    if isinstance(v, bool | np.bool_):
        return str(int(v))
    return "" if np.isnan(v) else f"{v:.10g}"


def _json_cell(v):
    """NaN in a sweep map means "not defined here" (no fall time for an upright run, no
    settling time for a fallen one): null in JSON."""
    if isinstance(v, bool | np.bool_):
        return bool(v)
    return None if np.isnan(v) else float(v)


#: In sweep.npz a time that is not defined at a grid point (NaN in the maps: no fall time
#: for an upright run, no settling time for a fallen one) is this value (times are >= 0).
UNDEFINED = -1.0


def write_sweep(out: Path, mr: np.ndarray, lr: np.ndarray, res: dict[str, np.ndarray],
                meta: dict, figure: Figure | None = None) -> None:
    """sweep.npz (undefined entries: :data:`UNDEFINED`), sweep.csv (empty), summary.json
    (null) as [M_R][L_r] arrays, and the heatmaps (if given)."""
    maps = {k: np.where(np.isnan(v), UNDEFINED, v) if v.dtype.kind == "f" else v
            for k, v in res.items()}
    atomic.write_with(out / "sweep.npz",
                      lambda p: np.savez_compressed(p.open("wb"), M_R=mr, L_r=lr, **maps))
    keys = sorted(res)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["M_R", "L_r", *keys])
    for i, m in enumerate(mr):
        for j, l in enumerate(lr):
            w.writerow([f"{m:g}", f"{l:g}", *(_cell(res[k][i, j]) for k in keys)])
    atomic.write_text(out / "sweep.csv", buf.getvalue())
    summary = {"grid": {"M_R": mr.tolist(), "L_r": lr.tolist()}, "settings": meta}
    for ctrl in [k.removesuffix("_fell") for k in res if k.endswith("_fell")]:
        summary[ctrl] = {k.removeprefix(ctrl + "_"): [[_json_cell(v) for v in row] for row in a]
                         for k, a in res.items() if k.startswith(ctrl + "_")}
    write_json(out / "summary.json", summary)
    if figure is not None:
        save_figure(figure, out / "sweep.png")
