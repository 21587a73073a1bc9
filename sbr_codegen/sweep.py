"""`sbr-codegen sweep`: stability maps of SMC and ESMC over the rider's (M_R, L_r).

Every grid point is one closed-loop run per controller, all in compiled batches spread
over the machine's cores (C threads), or over a Dask cluster (``--scheduler ADDRESS``,
or ``--workers N`` for Dask's own LocalCluster; ``pip install .[distributed]``).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from sbr_codegen import atomic
from sbr_codegen.scenario import CONTROLLERS, Scenario, ScenarioError, load, load_case

BATCH = 256  # runs per compiled batch call (and per Dask task)


def grid_spec(text: str, name: str, low: float = 0.0) -> np.ndarray:
    """'start:stop:count' -> count points from start to stop inclusive."""
    try:
        start, stop, count = text.split(":")
        a, b, n = float(start), float(stop), int(count)
    except ValueError:
        raise ScenarioError(f"{name} {text!r} is not allowed; expected start:stop:count, "
                            "e.g. 0:250:26") from None
    if n < 1 or not (np.isfinite(a) and np.isfinite(b)) or a < low or b < a:
        raise ScenarioError(f"{name} {text!r} is not allowed; need {low:g} <= start <= stop "
                            "and count >= 1")
    return np.linspace(a, b, n)


def run_points(sc: Scenario, points: np.ndarray, k_theta: dict[str, float],
               threads: int) -> dict[str, np.ndarray]:
    """Summaries for (M_R, L_r) rows of ``points``: per controller fell, fell_at, settling
    time, max |v_theta|, final estimates. Deterministic, independent of batching."""
    from sbr_codegen import generated as g
    from sbr_codegen import sim

    Ts = sc.sim["Ts"]
    shared = sim.run_signals(sc)
    out: dict[str, np.ndarray] = {}
    for ctrl in CONTROLLERS:
        gains = sc.gains[ctrl].copy()
        gains[0] = k_theta[ctrl]
        preps = [sim.prepare(sc, ctrl, p_plant=g.params(M_R=m, L_r=lr), gains=gains,
                              signals=shared)
                 for m, lr in points]
        sums = sim.simulate_batch(preps, threads)
        done = np.array([s["steps_done"] for s in sums])
        fell = np.array([s["fell"] for s in sums]) > 0
        last = np.array([s["last_outside_band"] for s in sums])
        settle = np.where(fell | (last >= done), np.nan, (last + 1) * Ts)
        out[f"{ctrl}_fell"] = fell
        out[f"{ctrl}_fell_at"] = np.where(fell, (done + 1) * Ts, np.nan)
        out[f"{ctrl}_settling_time"] = settle
        out[f"{ctrl}_max_abs_v_theta"] = np.array([s["max_abs_v_theta"] for s in sums])
        out[f"{ctrl}_M_R_hat"] = np.array([s["M_R_hat"] for s in sums])
        out[f"{ctrl}_L_r_hat"] = np.array([s["L_r_hat"] for s in sums])
    return out


def _dask_task(scenario_path: str, changes: dict, points: np.ndarray, k_theta: dict,
               case: int | None) -> dict[str, np.ndarray]:
    sc = load_case(case) if case is not None else load(Path(scenario_path))
    return run_points(sc.with_changes(**changes), points, k_theta, threads=1)


def sweep(sc: Scenario, mr: np.ndarray, lr: np.ndarray, k_theta: dict[str, float], *,
          threads: int = 2, client=None, progress=None, source=(None, None),
          changes: dict | None = None) -> dict[str, np.ndarray]:
    """Run the grid; arrays come back shaped [M_R][L_r]."""
    points = np.array([(m, l) for m in mr for l in lr])
    chunks = [points[i:i + BATCH] for i in range(0, len(points), BATCH)]
    parts: list[dict[str, np.ndarray]] = []
    if client is None:
        for i, chunk in enumerate(chunks):
            parts.append(run_points(sc, chunk, k_theta, threads))
            if progress:
                progress(min((i + 1) * BATCH, len(points)), len(points))
    else:
        path, case = source
        futures = [client.submit(_dask_task, path, changes or {}, c, k_theta, case, pure=False)
                   for c in chunks]
        for i, fut in enumerate(futures):
            parts.append(fut.result())
            if progress:
                progress(min((i + 1) * BATCH, len(points)), len(points))
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return {k: v.reshape(len(mr), len(lr)) for k, v in merged.items()}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mr", default="0:250:26", help="M_R grid start:stop:count [kg]")
    p.add_argument("--lr", default="0:3:16", help="L_r grid start:stop:count [m]")
    p.add_argument("--k-theta", type=float, default=2.0, help="K_theta for both controllers")
    p.add_argument("--duration", type=float, default=10.0, help="run length [s]")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--case", type=int, default=1, help="base scenario: paper case (default 1)")
    src.add_argument("--scenario", type=Path, help="base scenario TOML file")
    p.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="C threads")
    p.add_argument("--scheduler", help="Dask scheduler address (distributed run)")
    p.add_argument("--workers", type=int, help="start a Dask LocalCluster with N workers")
    p.add_argument("--out", type=Path, default=Path("results/sweep"), help="output folder")


def _client(args):
    if args.scheduler is None and args.workers is None:
        return None, None
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ScenarioError("--scheduler/--workers need Dask: pip install .[distributed]") \
            from None
    if args.scheduler:
        return Client(args.scheduler), None
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None)
    return Client(cluster), cluster


def run(args: argparse.Namespace) -> int:
    try:
        mr = grid_spec(args.mr, "--mr")
        lr = grid_spec(args.lr, "--lr")
        if not (args.k_theta > 0 and np.isfinite(args.k_theta)):
            raise ScenarioError(f"--k-theta {args.k_theta} is not allowed; expected > 0")
        if args.threads < 1:
            raise ScenarioError(f"--threads {args.threads} is not allowed; expected >= 1")
        if args.workers is not None and args.workers < 1:
            raise ScenarioError(f"--workers {args.workers} is not allowed; expected >= 1")
        base = load(args.scenario) if args.scenario else load_case(args.case)
        changes = {"duration": args.duration}
        sc = base.with_changes(**changes)
        client, cluster = _client(args)
    except ScenarioError as exc:
        print(f"sbr-codegen sweep: error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()

    def progress(done: int, total: int) -> None:
        print(f"\r{done}/{total} grid points per controller ({time.perf_counter() - t0:.1f} s)",
              end="", file=sys.stderr, flush=True)

    try:
        res = sweep(sc, mr, lr, {c: args.k_theta for c in CONTROLLERS}, threads=args.threads,
                    client=client, progress=progress, changes=changes,
                    source=(str(args.scenario) if args.scenario else None,
                            None if args.scenario else args.case))
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    elapsed = time.perf_counter() - t0
    print(file=sys.stderr)
    write(args.out, mr, lr, res, {"k_theta": args.k_theta, "duration": args.duration,
                                  "base": sc.name, "elapsed_seconds": elapsed})
    n = 2 * res["SMC_fell"].size
    print(f"{n} runs in {elapsed:.2f} s ({n / elapsed:.0f} runs/s); wrote {args.out}")
    return 0


def write(out: Path, mr: np.ndarray, lr: np.ndarray, res: dict[str, np.ndarray],
          meta: dict) -> None:
    """sweep.npz, sweep.csv, summary.json ([M_R][L_r] arrays) and the heatmaps."""
    from sbr_codegen import plots

    atomic.write_with(out / "sweep.npz",
                      lambda p: np.savez_compressed(p.open("wb"), M_R=mr, L_r=lr, **res))
    keys = sorted(res)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["M_R", "L_r", *keys])
    for i, m in enumerate(mr):
        for j, l in enumerate(lr):
            w.writerow([f"{m:g}", f"{l:g}", *(_cell(res[k][i, j]) for k in keys)])
    atomic.write_text(out / "sweep.csv", buf.getvalue())
    summary = {"grid": {"M_R": mr.tolist(), "L_r": lr.tolist()}, "settings": meta}
    for ctrl in CONTROLLERS:
        summary[ctrl] = {k.removeprefix(ctrl + "_"): [[_json_cell(v) for v in row] for row in a]
                         for k, a in res.items() if k.startswith(ctrl + "_")}
    atomic.write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    plots.sweep_figure(mr, lr, res, out / "sweep.png")


def _cell(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return str(int(v))
    return "" if np.isnan(v) else f"{v:.10g}"


def _json_cell(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    return None if np.isnan(v) else float(v)


def stability_boundary(mr: np.ndarray, lr: np.ndarray, fell: np.ndarray) -> dict[str, float | None]:
    """For each L_r, the smallest M_R on the grid at which the run fell (None: never)."""
    out = {}
    for j, l in enumerate(lr):
        idx = np.flatnonzero(fell[:, j])
        out[f"{l:g}"] = float(mr[idx[0]]) if idx.size else None
    return out
