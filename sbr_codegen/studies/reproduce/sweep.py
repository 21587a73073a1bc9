"""Stability maps of the scenario's controllers (SMC and ESMC unless selected otherwise) over
the rider's (M_R, L_r): data only, nothing written.

Every grid point is one closed-loop run per controller, all in compiled batches spread
over the machine's cores (C threads), or over a Dask cluster (:func:`dask_client`:
a scheduler address, or Dask's own LocalCluster; ``pip install .[distributed]``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np

from sbr_codegen.runtime import limits, sim
from sbr_codegen.runtime.controllers import controller
from sbr_codegen.runtime.scenario import Scenario

BATCH = 256  # runs per compiled batch call (and per Dask task)


#: The summaries of a run that a sweep keeps (each a map over the grid, ``<controller>_<key>``).
KEYS = ("fell", "fell_at", "settling_time", "max_abs_v_theta", "M_R_hat", "L_r_hat")


def run_runs(sc: Scenario, runs: list[tuple[str, float, float]], k_theta: dict[str, float],
             threads: int, signals: dict) -> dict[str, np.ndarray]:
    """Summaries of (controller, M_R, L_r) runs in one compiled batch.

    Parameters
    ----------
    sc : Scenario
        The base scenario (its rider replaced by each run's).
    runs : list of (str, float, float)
        Controller name, M_R [kg] and L_r [m] of each run.
    k_theta : dict
        K_theta replacing the scenario's for the controllers it names.
    threads : int
        C threads of the batch.
    signals : dict
        The input signals of ``sc`` (:func:`~sbr_codegen.runtime.sim.run_signals`), one
        copy shared by every run.

    Returns
    -------
    dict
        Per key of :data:`KEYS` an array over ``runs``: fell, fell_at (NaN if upright),
        settling time (NaN if fallen or never settled), max |v_theta|, final estimates.
    """
    Ts = sc.simulation.Ts
    gains = {}
    for ctrl in {c for c, _, _ in runs}:
        gains[ctrl] = sim.gains_of(sc, ctrl).copy()
        if ctrl in k_theta:
            gains[ctrl][controller(ctrl).gain_names.index("K_theta")] = k_theta[ctrl]
    preps = [sim.prepare(sc, c, p_plant=sc.plant_params(M_R=m, L_r=lr), gains=gains[c],
                         signals=signals) for c, m, lr in runs]
    sums = sim.simulate_batch(preps, threads)
    done = np.array([s["steps_done"] for s in sums])
    fell = np.array([s["fell"] for s in sums]) > 0
    last = np.array([s["last_outside_band"] for s in sums])
    return {"fell": fell, "fell_at": np.where(fell, (done + 1) * Ts, np.nan),
            "settling_time": np.where(fell | (last >= done), np.nan, (last + 1) * Ts),
            "max_abs_v_theta": np.array([s["max_abs_v_theta"] for s in sums]),
            "M_R_hat": np.array([s["M_R_hat"] for s in sums]),
            "L_r_hat": np.array([s["L_r_hat"] for s in sums])}


def run_points(sc: Scenario, points: np.ndarray, k_theta: dict[str, float],
               threads: int) -> dict[str, np.ndarray]:
    """Summaries for (M_R, L_r) rows of ``points``: per controller of the scenario the
    maps of :data:`KEYS` (``<controller>_<key>``); ``k_theta`` replaces the K_theta gain of
    the controllers it names. Deterministic, independent of batching."""
    shared = sim.run_signals(sc)
    out: dict[str, np.ndarray] = {}
    for ctrl in sc.simulation.controllers:
        res = run_runs(sc, [(ctrl, m, lr) for m, lr in points], k_theta, threads, shared)
        out.update({f"{ctrl}_{k}": v for k, v in res.items()})
    return out


def work(sc: Scenario, n_mr: int, n_lr: int, what: str | None = None) -> limits.Work:
    """What a sweep of an ``n_mr`` x ``n_lr`` grid over ``sc`` will run (every controller
    of the scenario at every point, summaries only)."""
    return limits.grid(sc, n_mr * n_lr, what or f"a {n_mr} x {n_lr} grid")


def sweep(sc: Scenario, mr: np.ndarray, lr: np.ndarray, k_theta: dict[str, float], *,
          threads: int = 2, client=None, progress=None) -> dict[str, np.ndarray]:
    """Run the grid (locally on ``threads`` C threads, or on a Dask ``client``, one
    single-threaded batch per task); arrays come back shaped [M_R][L_r]. Refused (before
    anything runs) beyond the scenario's [limits]."""
    limits.check(work(sc, len(mr), len(lr)), sc.limits, sc.source, "use a smaller grid")
    points = np.array([(m, l) for m in mr for l in lr])
    chunks = [points[i:i + BATCH] for i in range(0, len(points), BATCH)]
    parts: list[dict[str, np.ndarray]] = []
    if client is None:
        for i, chunk in enumerate(chunks):
            parts.append(run_points(sc, chunk, k_theta, threads))
            if progress:
                progress(min((i + 1) * BATCH, len(points)), len(points))
    else:
        futures = [client.submit(run_points, sc, c, k_theta, 1, pure=False) for c in chunks]
        for i, fut in enumerate(futures):
            parts.append(fut.result())
            if progress:
                progress(min((i + 1) * BATCH, len(points)), len(points))
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return {k: v.reshape(len(mr), len(lr)) for k, v in merged.items()}


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator:
    """A Dask client for ``sweep(client=...)``: None (local C threads) unless a scheduler
    address or a LocalCluster worker count is given."""
    if scheduler is None and workers is None:
        yield None
        return
    from dask.distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=None) as cluster, \
            Client(cluster) as client:
        yield client


def stability_boundary(mr: np.ndarray, lr: np.ndarray, fell: np.ndarray) -> dict[str, float | None]:
    """For each L_r, the smallest M_R on the grid at which the run fell (None: never)."""
    out = {}
    for j, l in enumerate(lr):
        idx = np.flatnonzero(fell[:, j])
        out[f"{l:g}"] = float(mr[idx[0]]) if idx.size else None
    return out
