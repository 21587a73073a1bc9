"""The computations of `sbr-codegen crosscheck`: the MuJoCo twin (``runtime/plants/``)
beside the generated models; typed results, nothing written.

Five parts (:func:`compute`):

1. :func:`linearisations`: A, B and the unstable pole at the upright of the paper's,
   the Lagrangian, the Lagrangian-relative and the MuJoCo model, at three riders;
2. :func:`responses`: open-loop responses to a voltage step on each input;
3. :func:`cases`: the paper's seven cases with every controller on MuJoCo beside the
   paper's plant (falls, settling, voltages, the EKF's final estimates);
4. the exported C controller against MuJoCo (:mod:`.crosscheck_firmware`);
5. :func:`differences`: the candidate causes of what differs, each switched off one at a
   time (:data:`SWITCHES`), and :func:`conclusions`: which of the paper's conclusions
   hold on MuJoCo, with the numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import limits, metrics, sim
from sbr_codegen.runtime.plants import mujoco as mj
from sbr_codegen.runtime.scenario import Scenario, load_case
from sbr_codegen.studies.claims import PAIR, paper_of

GENERATED = ("paper", "lagrangian", "lagrangian_relative")
MODELS = (*GENERATED, "mujoco")
RIDERS = ((0.0, 0.0), (80.0, 1.8), (200.0, 3.0))  # kg, m: lower limit, nominal, upper limit
CASES = tuple(range(1, 8))
EVERY = ("ESMC", "SMC", "LQR", "ELQR")
STEP_VOLTS, STEP_SECONDS = 1.0, 0.5  # the open-loop voltage step and its length
#: An estimate "finds the rider" within this fraction of the larger of the true and the
#: nominal value (a zero rider has no relative error; the nominal sets the scale).
ESTIMATE_BAND = 0.05
#: Runs per C thread in one batch: few enough that progress is told often, enough that a
#: run falling early leaves no thread idle for long.
RUNS_PER_BATCH = 4
Progress = Callable[[int], None]  # told the number of runs a finished batch made
Z6, Z2, Z3 = np.zeros(6), np.zeros(2), np.zeros(3)
I_MR, I_LR = g.ESTIMATED_INDEX


@dataclass(frozen=True)
class Linearisation:
    """One rider's linearisation at the upright, per model (A 6x6, B 6x2, 1/s)."""

    M_R: float
    L_r: float
    unstable_pole: dict[str, float]
    A: dict[str, np.ndarray]
    B: dict[str, np.ndarray]


@dataclass(frozen=True)
class Response:
    """The open-loop response to a step of ``volts`` on input ``name``, per model."""

    name: str
    volts: float
    t: np.ndarray
    x: dict[str, np.ndarray]  # model -> (n + 1, 6)


@dataclass(frozen=True)
class Outcome:
    """What a run's online summary says (sweep-style, no time series)."""

    fell: bool
    fell_at: float | None
    settling_time: float | None
    max_abs_v_theta: float | None
    M_R_hat_final: float
    L_r_hat_final: float


@dataclass(frozen=True)
class CaseResult:
    number: int
    title: str
    rider: tuple[float, float]
    paper_says: dict[str, bool]           # controller -> stable, as the paper reports
    paper_plant: dict[str, Outcome]
    mujoco: dict[str, Outcome]


@dataclass(frozen=True)
class Switch:
    """A candidate difference, switched off (or on) by scenario changes on one plant."""

    name: str
    plant: str
    what: str
    changes: dict = field(default_factory=dict)


#: The ladder from the paper's plant to MuJoCo, then MuJoCo with one candidate difference
#: switched off at a time (the yaw-inertia switch is set per rider, :func:`_changes`).
SWITCHES: tuple[Switch, ...] = (
    Switch("paper", "paper", "the paper's model (its Eq 36 pitch inertia, C (1 + sin^2))"),
    Switch("lagrangian", "lagrangian", "pitch inertia about the axle, the motor as a couple"),
    Switch("lagrangian_relative", "lagrangian_relative",
           "+ back-EMF from the wheel speed relative to the chassis"),
    Switch("mujoco", "mujoco", "the MuJoCo twin (3-D bodies, soft contacts with friction)"),
    Switch("mujoco_planar_yaw", "mujoco",
           "MuJoCo with the planar model's yaw inertia (the wheels' diametral inertia "
           "taken off the body's)"),
    Switch("mujoco_no_yaw_manoeuvre", "mujoco", "MuJoCo without the yaw reference",
           {"delta_amplitude": 0.0}),
    Switch("lagrangian_relative_no_yaw_manoeuvre", "lagrangian_relative",
           "the relative model without the yaw reference", {"delta_amplitude": 0.0}),
    Switch("mujoco_creep", "mujoco", "MuJoCo with creeping contacts (pyramidal cone, "
           "impratio 1, no noslip)",
           {"cone": "pyramidal", "impratio": 1.0, "noslip_iterations": 0}),
    Switch("mujoco_half_step", "mujoco", "MuJoCo at half its timestep", {}),
    Switch("mujoco_ekf_distrusts_yaw", "mujoco",
           "MuJoCo, the EKF trusting the yaw channels 1e8 times less (R of delta, delta_dot)"),
)


def linearisations(sc: Scenario) -> list[Linearisation]:
    """Part 1: (A, B) at x = 0, u = 0 of every model at :data:`RIDERS` (generated
    Jacobians; MuJoCo by central differences of its accelerations,
    :func:`sbr_codegen.runtime.plants.mujoco.linearize`)."""
    out = []
    for M_R, L_r in RIDERS:
        p = g.params(M_R=M_R, L_r=L_r)
        A, B = {}, {}
        for m in GENERATED:
            A[m], B[m], _ = g.model(m).dynamics_jacobians(Z6, Z2, p, Z3)
        A["mujoco"], B["mujoco"] = mj.linearize(sc, p)
        poles = {m: float(np.linalg.eigvals(a).real.max()) for m, a in A.items()}
        out.append(Linearisation(M_R, L_r, poles, A, B))
    return out


def responses(sc: Scenario, p: np.ndarray | None = None) -> list[Response]:
    """Part 2: from rest at the upright, :data:`STEP_VOLTS` on v_theta, then on v_delta,
    held for :data:`STEP_SECONDS` (open loop: the robot starts to fall)."""
    p = g.params() if p is None else p
    Ts = sc.simulation.Ts
    n = round(STEP_SECONDS / Ts)
    out = []
    for k, name in enumerate(g.INPUT_NAMES):
        u = np.zeros(2)
        u[k] = STEP_VOLTS
        xs = {}
        for m in GENERATED:
            rk4, x, h = g.model(m).rk4_step, [Z6], Ts / sc.simulation.substeps
            for _ in range(n):
                step = x[-1]
                for _ in range(sc.simulation.substeps):
                    step = rk4(step, u, p, Z3, h)
                x.append(step)
            xs[m] = np.array(x)
        run = mj.plant(sc, p)
        x = [run.reset(Z6)]
        x += [run.step(u, Z3, Ts)[0] for _ in range(n)]
        xs["mujoco"] = np.array(x)
        out.append(Response(name, STEP_VOLTS, np.arange(n + 1) * Ts, xs))
    return out


def _outcome(sc: Scenario, s: dict[str, float]) -> Outcome:
    m = metrics.summary_metrics(s, sim.fell_time(sc, s["steps_done"]), Ts=sc.simulation.Ts,
                                settle_band=sc.simulation.settle_band, skip=sc.simulation.skip)
    return Outcome(bool(m["fell"]), m["fell_at"], m["settling_time"], m["max_abs_v_theta"],
                   float(s["M_R_hat"]), float(s["L_r_hat"]))


def _run_all(jobs: list[tuple[Scenario, str]], threads: int,
             progress: Progress | None = None) -> list[Outcome]:
    """Summaries of (scenario, controller) runs in compiled batches on ``threads``, told to
    ``progress`` batch by batch (:data:`RUNS_PER_BATCH` runs per thread)."""
    out: list[Outcome] = []
    step = RUNS_PER_BATCH * max(1, threads)
    for i in range(0, len(jobs), step):
        part = jobs[i:i + step]
        preps = [sim.prepare(sc, c) for sc, c in part]
        out += [_outcome(sc, s) for (sc, _), s in
                zip(part, sim.simulate_batch(preps, threads), strict=True)]
        if progress:
            progress(len(part))
    return out


def n_runs(cases_: dict[int, Scenario]) -> int:
    """The runs :func:`compute` makes (parts 3 and 5), the total a progress bar counts."""
    return len(cases_) * (2 * len(EVERY) + sum(len(_controllers(s)) for s in SWITCHES))


def scenarios(duration: float | None = None, case_numbers=CASES) -> dict[int, Scenario]:
    """The paper's cases with every controller (:data:`EVERY`), at ``duration``."""
    changes = {} if duration is None else {"duration": duration}
    return {n: load_case(n).with_changes(controllers=list(EVERY), **changes)
            for n in case_numbers}


def work(cases_: dict[int, Scenario]) -> limits.Work:
    """The runs of parts 3 and 5 (each case: every controller on two plants, the paper's
    pair on every switch) and part 4's two runs of case 1."""
    parts = []
    for sc in cases_.values():
        n_runs = 3 * len(EVERY) + sum(len(_controllers(s)) for s in SWITCHES)
        parts.append(limits.runs(sc.with_changes(model="mujoco"), n_runs, what="crosscheck"))
    return limits.combine(f"crosscheck of {len(cases_)} cases", *parts)


def _paper_says(sc: Scenario) -> dict[str, bool]:
    p = paper_of(sc)
    said = {"ESMC": p.esmc_stable, "SMC": p.smc_stable}
    return {c: bool(v) for c, v in said.items() if v is not None}


def cases(cases_: dict[int, Scenario], threads: int = 2,
          progress: Progress | None = None) -> list[CaseResult]:
    """Part 3: every controller of each case on the paper's plant and on MuJoCo."""
    jobs = [(sc.with_changes(model=m), c) for sc in cases_.values()
            for m in ("paper", "mujoco") for c in sc.simulation.controllers]
    done = iter(_run_all(jobs, threads, progress))
    out = []
    for n, sc in cases_.items():
        by_plant = {m: {c: next(done) for c in sc.simulation.controllers}
                    for m in ("paper", "mujoco")}
        out.append(CaseResult(n, sc.title, (sc.rider.M_R, sc.rider.L_r), _paper_says(sc),
                              by_plant["paper"], by_plant["mujoco"]))
    return out


def planar_yaw_factor(sc: Scenario, p: np.ndarray) -> float:
    """The yaw_inertia_factor that gives MuJoCo the planar models' total yaw inertia: the
    body's J_delta less the wheels' two diametral inertias M_W R^2 / 4 (which the planar
    models lack), as a fraction of J_delta (Eq 5)."""
    b = mj.mjcf.bodies(p, sc.mujoco)
    return 1.0 - 2 * b["I_wheel_diam"] / (b["I_yaw"] / sc.mujoco.yaw_inertia_factor)


def _changes(switch: Switch, sc: Scenario) -> dict:
    if switch.name == "mujoco_planar_yaw":
        return {"yaw_inertia_factor": planar_yaw_factor(sc, sc.plant_params())}
    if switch.name == "mujoco_half_step":
        return {"timestep": sc.mujoco.timestep / 2}
    if switch.name == "mujoco_ekf_distrusts_yaw":
        R = sc.ekf.R.copy()
        R[4, 4] *= 1e8
        R[5, 5] *= 1e8
        return {"R": R}
    return switch.changes


@dataclass(frozen=True)
class Difference:
    """One switch's outcomes, case -> controller -> Outcome (the paper's pair)."""

    switch: Switch
    outcomes: dict[int, dict[str, Outcome]]


def _controllers(switch: Switch) -> tuple[str, ...]:
    """Every controller on the ladder's four plants; the paper's pair on the switches."""
    return EVERY if switch.name in MODELS else PAIR


def differences(cases_: dict[int, Scenario], threads: int = 2,
                progress: Progress | None = None) -> list[Difference]:
    """Part 5: every case on every rung of :data:`SWITCHES` (every controller on the four
    plants, ESMC and SMC on the switches)."""
    jobs = [(sc.with_changes(model=s.plant, **_changes(s, sc)), c)
            for s in SWITCHES for sc in cases_.values() for c in _controllers(s)]
    done = iter(_run_all(jobs, threads, progress))
    return [Difference(s, {n: {c: next(done) for c in _controllers(s)} for n in cases_})
            for s in SWITCHES]


@dataclass(frozen=True)
class Conclusion:
    """One of the paper's conclusions: whether it holds on the paper's plant and on MuJoCo,
    and the numbers that decide it."""

    claim: str
    on_paper_plant: bool | None
    on_mujoco: bool | None
    evidence: str


def _found(estimate: float, truth: float, nominal: float) -> bool:
    return abs(estimate - truth) <= ESTIMATE_BAND * max(truth, nominal)


def _fate(o: Outcome) -> str:
    return "upright" if not o.fell else f"fell at {o.fell_at:.2f} s"


def conclusions(results: list[CaseResult]) -> list[Conclusion]:
    """Which of the paper's conclusions hold, on each plant."""
    by = {r.number: r for r in results}
    out = []
    if 1 in by:
        r = by[1]
        holds = {m: not o["ESMC"].fell and o["SMC"].fell
                 for m, o in (("paper", r.paper_plant), ("mujoco", r.mujoco))}
        out.append(Conclusion(
            "Case 1 (200 kg, 3 m, K_theta = 2): ESMC holds where SMC falls", holds["paper"],
            holds["mujoco"], f"paper plant: ESMC {_fate(r.paper_plant['ESMC'])}, SMC "
            f"{_fate(r.paper_plant['SMC'])}; MuJoCo: ESMC {_fate(r.mujoco['ESMC'])}, SMC "
            f"{_fate(r.mujoco['SMC'])}"))
    for c in PAIR:
        said = [r for r in results if c in r.paper_says]
        if said:
            agree = {m: [r.number for r in said
                         if (not getattr(r, m)[c].fell) == r.paper_says[c]]
                     for m in ("paper_plant", "mujoco")}
            out.append(Conclusion(
                f"{c}'s stability in every case as the paper reports it",
                len(agree["paper_plant"]) == len(said), len(agree["mujoco"]) == len(said),
                f"agrees in cases {agree['paper_plant']} on the paper plant, "
                f"{agree['mujoco']} on MuJoCo, of {[r.number for r in said]}"))
    nominal = (float(g.NOMINAL[I_MR]), float(g.NOMINAL[I_LR]))
    for k, (name, unit) in enumerate((("M_R", "kg"), ("L_r", "m"))):
        rows = [r for r in results if not r.mujoco["ESMC"].fell and (k == 0 or r.rider[0] > 0)]
        if not rows:
            continue
        finds = {}
        text = []
        for plant in ("paper_plant", "mujoco"):
            est = [(getattr(r, plant)["ESMC"].M_R_hat_final, getattr(r, plant)["ESMC"]
                    .L_r_hat_final)[k] for r in rows]
            finds[plant] = all(_found(e, r.rider[k], nominal[k]) for e, r in
                               zip(est, rows, strict=True))
            text.append(f"{plant.replace('_', ' ')}: " + ", ".join(
                f"case {r.number} {e:.3g} {unit} (true {r.rider[k]:g})"
                for e, r in zip(est, rows, strict=True)))
        out.append(Conclusion(
            f"The EKF finds {name} (final estimate within {100 * ESTIMATE_BAND:g} % of the "
            f"larger of the true and the nominal {name})" + (
                "; L_r only where there is a rider (M_R > 0 makes it identifiable)"
                if k else ""), finds["paper_plant"], finds["mujoco"], "; ".join(text)))
    if 4 in by:
        r = by[4]
        less = {m: (not o["ESMC"].fell and o["ESMC"].max_abs_v_theta is not None
                    and o["SMC"].max_abs_v_theta is not None
                    and o["ESMC"].max_abs_v_theta < o["SMC"].max_abs_v_theta)
                for m, o in (("paper", r.paper_plant), ("mujoco", r.mujoco))}
        out.append(Conclusion(
            "Case 4 (Table 7): ESMC at K_theta = 2 needs less voltage than SMC at 50",
            less["paper"], less["mujoco"], "max |v_theta| ESMC / SMC: paper plant "
            f"{r.paper_plant['ESMC'].max_abs_v_theta:.3g} / "
            f"{r.paper_plant['SMC'].max_abs_v_theta:.3g} V; MuJoCo "
            f"{r.mujoco['ESMC'].max_abs_v_theta:.3g} / {r.mujoco['SMC'].max_abs_v_theta:.3g} V"))
    return out


@dataclass(frozen=True)
class Crosscheck:
    """Every part's result (:func:`compute`)."""

    settings: dict
    linearisations: list[Linearisation]
    responses: list[Response]
    cases: list[CaseResult]
    firmware: object  # crosscheck_firmware.Firmware, or None when not run
    differences: list[Difference]
    conclusions: list[Conclusion]


def compute(cases_: dict[int, Scenario], firmware=None, threads: int = 2,
            progress: Progress | None = None) -> Crosscheck:
    """Parts 1-3 and 5 (part 4, the firmware loop, is run by the caller, who exports the
    controller: :func:`sbr_codegen.studies.crosscheck_firmware.firmware`); ``progress``
    is told the number of runs each finished batch made (:func:`n_runs` in all)."""
    base = next(iter(cases_.values())).with_changes(model="mujoco")
    results = cases(cases_, threads, progress)
    settings = {"mujoco": {k: v for k, v in vars(base.mujoco).items()},
                "duration": base.simulation.duration, "Ts": base.simulation.Ts}
    return Crosscheck(settings, linearisations(base), responses(base), results, firmware,
                      differences(cases_, threads, progress), conclusions(results))
