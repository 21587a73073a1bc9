"""The whole reproduction (`sbr-codegen reproduce`) as data: every case (its runs by
:func:`~sbr_codegen.studies.reproduce.cases.run_scenario`, its ESMC again under the R
alternative, :func:`~sbr_codegen.studies.reproduce.cases.r_alternative`) on worker
processes, beside the Fig 29 sweep on the grid of :data:`sbr_codegen.studies.claims.FIG29`
(in a process of its own, :class:`SweepProcess`), the rider geometry of Fig 28 and Table 7,
in one typed :class:`Reproduction`. Nothing is written (callbacks let the command write
each case's files in the process that ran it).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import functools
import gc
import multiprocessing
import signal
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass, field
from multiprocessing.connection import wait

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import limits, lqr, sim
from sbr_codegen.runtime.controllers import controller
from sbr_codegen.runtime.scenario import Scenario, load_case
from sbr_codegen.studies.claims import FIG29, PAIR, paper_of
from sbr_codegen.studies.reproduce import boundary, sweep, table7
from sbr_codegen.studies.reproduce.cases import (
    R_ALTERNATIVE,
    CaseResult,
    judge_ekf,
    r_alternative,
    run_scenario,
    settings_of,
)
from sbr_codegen.studies.sensors import to_json as sensors_json
from sbr_codegen.timing import PartTimes


@dataclass
class Reproduction:
    """Everything `sbr-codegen reproduce` reports: the settings, each case's result, Fig 28
    (rider geometry), the Fig 29 sweep's summary, the R alternative; Table 7 measured and the
    calibrated column when the command adds them."""

    settings: dict
    cases: dict[int, CaseResult]
    fig28: dict
    sensitivity: dict
    ekf_R_alternative: dict
    table7: dict | None = None
    calibrated: dict | None = None
    sensors: dict | None = None  # reproduce --sensors: studies.sensors.rerun's result
    extra: dict = field(default_factory=dict)  # e.g. elapsed and profile seconds

    def to_json(self) -> dict:
        """``summary.json``: every part, cases keyed by their number as a string."""
        out = {"settings": self.settings,
               "cases": {str(n): r.to_json() for n, r in self.cases.items()},
               "fig28": self.fig28, "sensitivity": self.sensitivity,
               "ekf_R_alternative": self.ekf_R_alternative}
        if self.table7 is not None:
            out["table7"] = self.table7
        if self.calibrated is not None:
            out["calibrated"] = {**self.calibrated, "cases": {
                str(n): r.to_json() for n, r in self.calibrated["cases"].items()}}
        if self.sensors is not None:
            out["sensors"] = sensors_json(self.sensors, self.cases)
        return {**out, **self.extra}


def rider_geometry() -> dict:
    """Fig 28: L and J_r against +10 % steps of L_r and of M_R from the nominal rider
    (Eqs 26-27 through the generated ``geometry``)."""
    steps = np.arange(0, 11) * 0.10
    i_mr, i_lr = g.ESTIMATED_INDEX

    def geo(**kw) -> tuple[float, float]:  # (L, J_r)
        _, L, J_r, _ = g.geometry(g.params(**kw))
        return L, J_r

    by_lr = np.array([geo(L_r=g.NOMINAL[i_lr] * (1 + s)) for s in steps])
    by_mr = np.array([geo(M_R=g.NOMINAL[i_mr] * (1 + s)) for s in steps])
    return {"steps": steps, "L_vs_L_r": by_lr[:, 0], "J_r_vs_L_r": by_lr[:, 1],
            "L_vs_M_R": by_mr[:, 0], "J_r_vs_M_R": by_mr[:, 1]}


def _sensitivity_grid(duration: float | None, model: str = "paper"
                      ) -> tuple[Scenario, np.ndarray, np.ndarray]:
    """The scenario and the (M_R, L_r) axes of the Fig 29 sweep (with the paper's point),
    on the plant ``model``."""
    sc = load_case(FIG29.case).with_changes(duration=duration or FIG29.duration, model=model)
    return (sc, *FIG29.axes(paper_of(sc)))


def sensitivity(duration: float | None, model: str = "paper",
                progress: Callable | None = None, threads: int = 2) -> tuple[dict, dict]:
    """Fig 29's claims at case 1's low gains (K_theta = 2) on the plant ``model``, the
    boundary located by bisection along M_R on each L_r line of the grid
    (:func:`~sbr_codegen.studies.reproduce.boundary.locate`): the summary and the maps
    (grid, maps, runs made); ``progress`` as :func:`boundary.locate`'s, on ``threads`` C
    threads (the default: sweep's)."""
    sc, mr, lr = _sensitivity_grid(duration, model)
    p, k = paper_of(sc), {c: float(sc.gains[c][0]) for c in PAIR}
    m0, l0, m_max = p.fig29_smc_unstable_M_R, p.fig29_smc_unstable_L_r, \
        p.fig29_esmc_stable_up_to_M_R
    res = boundary.locate(sc, mr, lr, k, threads=threads, progress=progress)
    i, j = int(np.flatnonzero(mr == m0)[0]), int(np.flatnonzero(lr == l0)[0])
    esmc_ok = ~res["ESMC_fell"][mr <= m_max]
    summary = {"duration": sc.simulation.duration, "M_R": mr.tolist(), "L_r": lr.tolist(),
               "K_theta": k, "paper": {"smc_unstable_at": [m0, l0], "esmc_stable_up_to": m_max},
               f"SMC_fell_at_{m0:g}kg_{l0:g}m": bool(res["SMC_fell"][i, j]),
               f"ESMC_upright_everywhere_up_to_{m_max:g}kg": bool(esmc_ok.all()),
               "ESMC_fell_anywhere": bool(res["ESMC_fell"].any()),
               "SMC_boundary": sweep.stability_boundary(mr, lr, res["SMC_fell"]),
               "ESMC_boundary": sweep.stability_boundary(mr, lr, res["ESMC_fell"]),
               "method": "bisection along M_R on each L_r line",
               "runs": {c: int(res[f"{c}_ran"].sum()) for c in PAIR}}
    grid = {"M_R": mr, "L_r": lr, "maps": res,
            "meta": {"k_theta": k["SMC"], "duration": sc.simulation.duration, "base": sc.name}}
    return summary, grid


def rerun(scenarios: dict[int, Scenario]) -> dict:
    """The cases again under other settings (``--defaults FILE``, e.g. calibrated): each
    case's metrics and verdicts, for the report's "calibrated" column."""
    results = {n: run_scenario(sc)[1] for n, sc in scenarios.items()}
    return {"settings": settings_of(next(iter(scenarios.values()))), "cases": results}


OnCase = Callable[[int, Scenario, dict[str, sim.Run], CaseResult, PartTimes], None]


def reproduce_work(scenarios: dict[int, Scenario], sensitivity_duration: float | None,
                   workers: int = 1) -> limits.Work:
    """What :func:`reproduce` will run, estimated before it runs: per case its controllers
    keeping their series and its ESMC again (R alternative), ``workers`` cases at a time,
    beside the Fig 29 sweep."""
    first = next(iter(scenarios.values())).simulation
    sens, mr, lr = _sensitivity_grid(sensitivity_duration, first.model)
    per_case = [limits.runs(sc, len(sc.simulation.controllers) + 1,
                            kept=len(sc.simulation.controllers)) for sc in scenarios.values()]
    sweep_work = limits.grid(sens, mr.size * lr.size, "the Fig 29 sweep")
    total = limits.combine(f"{len(scenarios)} case(s) and the Fig 29 sweep of "
                           f"{sens.simulation.duration:g} s runs at Ts = {first.Ts:g} s",
                           *per_case, sweep_work)
    at_once = min(workers, len(scenarios)) * max(w.peak_bytes for w in per_case)
    return dataclasses.replace(total, peak_bytes=at_once + sweep_work.peak_bytes)


#: A worker's job: ("case", n, scenario) or ("alternative", n, scenario).
Job = tuple[str, int, Scenario]


def jobs(scenarios: dict[int, Scenario]) -> list[Job]:
    """The workers' jobs in the order they are handed out: every case's runs (with its
    figures and files), then the R alternative's runs, short ones (one ESMC run each) that
    keep both workers busy to the end instead of one waiting for the other's last case."""
    return [(kind, n, sc) for kind in ("case", "alternative") for n, sc in scenarios.items()]


def _task(job: Job, on_case: OnCase | None) -> tuple[CaseResult | dict, dict[str, float]]:
    """One job (in a worker process), with its seconds per part: a case's runs and metrics
    (:func:`run_scenario`), then ``on_case`` on its runs; or its ESMC under the R
    alternative (:func:`r_alternative`)."""
    kind, n, sc = job
    times = PartTimes()
    if kind == "alternative":
        return r_alternative(sc, times), times.seconds
    runs, res = run_scenario(sc, times)
    if on_case is not None:
        on_case(n, sc, runs, res, times)
    return res, times.seconds


class SweepProcess:
    """Fig 29's boundary (:func:`sensitivity`) located in a process forked at construction,
    so that it runs while this process goes on (`reproduce` starts it before importing the
    figure code and solving the designed gains, on the core that would otherwise wait).
    Its result comes back through a pipe (:meth:`result`); as a context manager the
    process is stopped on the way out (at once if still running: SIGTERM's default action,
    it ignores Ctrl-C and leaves that to this process)."""

    def __init__(self, duration: float | None, model: str = "paper") -> None:
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_sweep_child,
                                   args=(self._conn, child, duration, model), daemon=True)
        self.process.start()
        child.close()  # here only the reading end: the pipe ends with the process

    def result(self, check: Callable[[], None]) -> tuple[dict, dict, dict[str, float]]:
        """The summary and the grid of :func:`sensitivity` and the seconds it took (part
        "sweep"), once the process sends them; ``check()`` between waits raises when the
        command stops early."""
        while not wait([self._conn, self.process.sentinel], timeout=0.05):
            check()
        try:
            ok, value = self._conn.recv()
        except EOFError:
            raise RuntimeError("the Fig 29 sweep's process ended without its result "
                               f"(exit code {self.process.exitcode})") from None
        if not ok:
            raise value
        return value

    def __enter__(self) -> SweepProcess:
        return self

    def __exit__(self, *_) -> None:
        self.process.terminate()  # nothing if it already ended
        self.process.join()
        self._conn.close()


def _sweep_child(reader, conn, duration: float | None, model: str) -> None:
    """In the forked process: :func:`sensitivity` sent through ``conn`` as (True, (summary,
    grid, seconds)), or (False, the exception); ``reader``, the command's end of the pipe,
    closed here first. On one C thread: it starts beside this command's one busy thread
    (imports, gain design), then shares the cores with the case workers."""
    reader.close()  # so that the pipe breaks (instead of filling) if the command is gone
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the command stops this process itself
    times = PartTimes()
    try:
        with times("sweep"):
            summary, grid = sensitivity(duration, model, threads=1)
        message = (True, (summary, grid, times.seconds))
    except Exception as exc:  # raised again where the result is awaited
        message = (False, exc)
    with contextlib.suppress(OSError):  # the command is gone (killed outright): no one to tell
        conn.send(message)


def _sweep_task(scenarios: dict[int, Scenario], sweep_process: SweepProcess, times: PartTimes,
                on_sweep: Callable[[dict, PartTimes], None] | None,
                check: Callable) -> tuple[dict, table7.Runs | None]:
    """Fig 29's boundary from ``sweep_process``, ``on_sweep`` on it, then Table 7's own runs
    (on a thread; ``check()`` between batches raises when the command stops early)."""
    sens, grid, seconds = sweep_process.result(check)
    times.add(seconds)
    if on_sweep is not None:
        on_sweep(grid, times)
    with times("sweep"):
        return sens, table7.run(scenarios, progress=check)


def _design(scenarios: dict[int, Scenario]) -> None:
    """Solve every designed gain (LQR's, ELQR's table) once, here: forked workers inherit
    the per-process caches instead of each solving them again."""
    for sc in scenarios.values():
        for c in sc.simulation.controllers:
            sim.gains_of(sc, c)
            if controller(c).designed and controller(c).estimated:
                lqr.schedule(sc)


def reproduce(scenarios: dict[int, Scenario], sensitivity_duration: float | None,
              on_case: OnCase | None = None,
              on_done: Callable[[int, CaseResult, float], None] | None = None,
              on_sweep: Callable[[dict, PartTimes], None] | None = None, workers: int = 1,
              times: PartTimes | None = None, sweep_process: SweepProcess | None = None
              ) -> Reproduction:
    """Every case's runs, metrics and verdicts, the R alternative and the EKF verdicts
    (Figs 16-17); Fig 28, the Fig 29 boundary's summary and Table 7 measured.

    The cases run on ``workers`` processes (forked, so they share what is imported);
    ``on_case(n, sc, runs, res, times)`` runs there on each case's runs (e.g. to write
    them; it must pickle: a module-level function or a ``functools.partial`` of one), and
    ``on_done(n, res, seconds)`` here, in case order, as each case is done (``seconds``:
    what the case took in its process). Meanwhile the Fig 29 boundary is located in
    ``sweep_process`` (a :class:`SweepProcess` of ``sensitivity_duration`` and the cases'
    plant, started here if not given), awaited on a thread of this process, then
    ``on_sweep(grid, times)`` runs on that thread with its grid and maps, then Table 7's
    payload and saturated runs (:func:`table7.run`; their C threads release the GIL).
    ``times`` gets the seconds of every part, summed over the processes and threads. Freed
    memory is kept for the next arrays (:func:`keep_freed_memory`); the cyclic garbage
    collector skips what is alive before the workers fork (:func:`_gc_frozen`). If anything
    raises here (Ctrl-C, SIGTERM through the command line, an error), the worker processes
    are stopped at once and the thread at its next batch before the exception goes on.
    """
    work = reproduce_work(scenarios, sensitivity_duration, workers)
    limits.check(limits.combine(f"{work.what} and Table 7", work, table7.work(scenarios)),
                 next(iter(scenarios.values())).limits, "reproduce", "use shorter durations")
    times = times or PartTimes()
    task = functools.partial(_task, on_case=on_case)
    model = next(iter(scenarios.values())).simulation.model
    stop = threading.Event()  # set when the command stops early: the thread gives up
    with contextlib.ExitStack() as stack:
        if sweep_process is None:
            sweep_process = stack.enter_context(SweepProcess(sensitivity_duration, model))
        keep_freed_memory()  # (this process and the workers: they inherit it)
        _design(scenarios)
        stack.enter_context(_gc_frozen())  # after the design, before the forks
        if workers > 1:  # the processes fork at the first submit, before the thread starts
            pool, done, procs = _map_on_processes(stack, task, jobs(scenarios), workers)
        else:
            pool, done, procs = None, map(task, jobs(scenarios)), set()
        thread = stack.enter_context(ThreadPoolExecutor(1))
        sweep_future = thread.submit(_sweep_task, scenarios, sweep_process, times, on_sweep,
                                     functools.partial(_check, stop))
        stack.push(functools.partial(_stop_early, stop, pool, procs))  # the first on exit
        results, r_alt = {}, {"R_diag": R_ALTERNATIVE, "cases": {}}
        for n in scenarios:  # in the jobs' order: the cases, then their R alternatives
            results[n], seconds = next(done)
            times.add(seconds)
            if on_done is not None:
                on_done(n, results[n], sum(seconds.values()))
        for n in scenarios:
            r_alt["cases"][str(n)], seconds = next(done)
            times.add(seconds)
            judge_ekf(results[n], r_alt["cases"][str(n)], times)
        sens, table7_runs = sweep_future.result()
    first = next(iter(scenarios.values()))
    return Reproduction(settings_of(first), results, rider_geometry(), sens, r_alt,
                        table7.measure(scenarios, results, runs=table7_runs))


#: glibc's mallopt parameters (malloc.h) and the values `reproduce` sets: blocks up to 32 MiB
#: (a 60 s run's series are about 3 MiB each) from the heap rather than a mapping of their
#: own, and up to 256 MiB of freed heap kept for the next ones (a case's runs hold ~100 MiB).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
TRIM_BYTES, MMAP_BYTES = 256 << 20, 32 << 20


def keep_freed_memory() -> bool:
    """Let freed memory serve the next runs' arrays (glibc; elsewhere nothing): every run
    allocates its series anew, and by default each large block is a fresh mapping whose
    pages fault in one by one and go back to the system when freed. Kept, `reproduce`
    makes about 40 % fewer page faults and spends about 0.2 s less CPU in the kernel
    (measured over its processes, which inherit the setting when they fork; :func:`reproduce`
    sets it before they do). Whether glibc took both settings."""
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_BYTES)) & bool(mallopt(M_TRIM_THRESHOLD,
                                                                      TRIM_BYTES))


@contextlib.contextmanager
def _gc_frozen() -> Iterator[None]:
    """Everything alive now out of the cyclic garbage collector's reach until the block
    ends (``gc.freeze``, as the ``gc`` docs advise before a fork): the forked workers'
    collections neither walk nor copy (copy-on-write) the pages of what they inherit, and
    this process's collections skip the imports' objects too (they took about 0.2 s of
    `reproduce`'s CPU in this process). Reference counting still frees what dies; unfrozen
    on the way out."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


class Stopped(Exception):
    """The command stops early (a signal, Ctrl-C, an error elsewhere): the sweep thread
    gives up at its next check."""


def _check(stop: threading.Event, *_progress) -> None:
    """Raise :class:`Stopped` once ``stop`` is set (called between batches)."""
    if stop.is_set():
        raise Stopped


def _map_on_processes(stack: contextlib.ExitStack, task: Callable, items: list, workers: int
                      ) -> tuple[ProcessPoolExecutor, Iterator, set]:
    """``map(task, items)`` on forked worker processes that take SIGTERM's default action
    (a stopped worker ends at once), with the set of those processes."""
    before = set(multiprocessing.active_children())
    pool = stack.enter_context(ProcessPoolExecutor(
        min(workers, len(items)), mp_context=multiprocessing.get_context("fork"),
        initializer=signal.signal, initargs=(signal.SIGTERM, signal.SIG_DFL)))
    done = pool.map(task, items)  # forks every worker now
    return pool, done, set(multiprocessing.active_children()) - before


def _stop_early(stop: threading.Event, pool: ProcessPoolExecutor | None, procs: set,
                exc_type, *_) -> bool:
    """On the way out of a block that raised: tell the thread to give up and stop the
    worker processes now (instead of letting them finish their cases)."""
    if exc_type is not None:
        stop.set()
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
            for worker in procs:
                worker.terminate()
            for worker in procs:
                worker.join()
    return False
