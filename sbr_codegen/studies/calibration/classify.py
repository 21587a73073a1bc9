"""Every claim of the paper under the default and the calibrated settings, classified.

- *reproduced*: ours agrees under the defaults and somewhere in the fitted region;
- *explained*: ours disagrees under the defaults but agrees somewhere in the fitted region
  (the calibrated point, or a point of a flat direction's range): an open setting explains it;
- *contradiction*: ours disagrees at every evaluated point of the fitted region. The
  evidence is the range ours takes over those points; for a stability verdict also a scan
  of compiled runs over the sampling time, the initial state and the yaw reference across
  the whole box, and, for SMC, the closed-loop linearisation at the upright equilibrium.

"Agrees" is :func:`sbr_codegen.studies.claims.agrees`, the one rule the report uses too.
This module computes and returns data; it writes nothing.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.studies.calibration.calibrate import Fit
from sbr_codegen.studies.calibration.evaluate import Evaluator
from sbr_codegen.studies.calibration.open_settings import SETTINGS, with_settings
from sbr_codegen.studies.claims.catalog import Claim

MAX_REGION_SAMPLES = 8


@dataclass(frozen=True)
class Classification:
    key: str
    label: str
    paper: float | bool
    default: float | bool | None
    calibrated: float | bool | None
    klass: str              # "reproduced" | "explained" | "contradiction"
    fitted: bool            # used in the fit (else a prediction)
    changed: bool           # agreement differs between default and calibrated settings
    evidence: str


def region_samples(f: Fit, limit: int = MAX_REGION_SAMPLES) -> list[dict[str, float]]:
    """Points of the fitted region at the ends of the undetermined settings' ranges."""
    picks: list[dict[str, float]] = []
    for n in f.undetermined:
        if n not in f.active:
            continue
        for pick in (min, max):
            v = pick(f.region, key=lambda r, n=n: r[n])
            if all(v is not q for q in picks):
                picks.append(v)
    return picks[:limit]


def linear_growth(sc: Scenario, ctrl: str, Ts: float, eps: float = 1e-7) -> dict:
    """Largest pole of the sampled SMC closed loop linearised at the upright equilibrium
    (plant RK4 over Ts with the held voltage, the controller with the nominal rider):
    |lambda| and the growth rate ln|lambda| / Ts [1/s]."""
    if ctrl != "SMC":
        raise ValueError("the linearisation covers SMC (ESMC adds the EKF's dynamics)")
    plant = g.model(sc.simulation.model)
    p_true, p_ctrl = sc.plant_params(), sc.robot_params()
    n_sub = sc.simulation.substeps
    h = Ts / n_sub

    def step(x: np.ndarray) -> np.ndarray:
        u = np.array(g.smc(x, np.zeros(g.NREF), p_ctrl, sc.gains[ctrl])[:g.NU])
        for _ in range(n_sub):
            x = plant.rk4_step(x, u, p_true, np.zeros(g.ND), h)
        return x

    J = np.stack([(step(eps * e) - step(-eps * e)) / (2 * eps) for e in np.eye(g.NX)], axis=1)
    lam = np.linalg.eigvals(J)
    k = int(np.argmax(np.abs(lam)))
    return {"Ts": Ts, "abs_lambda": float(abs(lam[k])),
            "growth_per_s": float(np.log(abs(lam[k])) / Ts)}


def stability_scan(sc: Scenario, ctrl: str, values: dict[str, float], threads: int = 2
                   ) -> dict:
    """Compiled runs (summaries) of one controller over the box: Ts at five points, the
    initial state scaled by -10 ... 10, the yaw amplitude at the box's ends."""
    ts = np.geomspace(SETTINGS["Ts"].lo, SETTINGS["Ts"].hi, 5)
    scales = (-10.0, -1.0, -0.1, 0.1, 1.0, 10.0)
    amps = (SETTINGS["delta_amplitude"].lo, SETTINGS["delta_amplitude"].hi)
    preps, grid = [], []
    for T, amp in itertools.product(ts, amps):
        base = with_settings(sc, dict(values, Ts=float(T), delta_amplitude=amp))
        signals = sim.run_signals(base)
        for s in scales:
            preps.append(sim.prepare(base, ctrl, x0=base.x0 * s, signals=signals))
            grid.append((float(T), amp, s))
    fell = [bool(r["fell"]) for r in sim.simulate_batch(preps, threads)]
    return {"runs": len(preps), "fell": sum(fell), "upright": len(fell) - sum(fell),
            "Ts": ts.tolist(), "x0_scales": list(scales), "delta_amplitudes": list(amps)}


def classify(f: Fit, claims: dict[str, Claim], scenarios: dict[int, Scenario],
             threads: int = 2) -> tuple[list[Classification], dict]:
    """Verdicts for every claim, and the evidence computed for them (scans, poles)."""
    ev = Evaluator(scenarios, claims, threads)
    keys = list(claims)
    samples = region_samples(f)
    default, calibrated = ev.measure([f.start, f.values], keys)
    pending = [k for k in keys if not claims[k].agrees(calibrated[k].value)]
    others = ev.measure(samples, pending) if pending and samples else []
    evidence: dict = {"region_points": len(samples) + 1, "runs": 0, "scans": {}, "poles": {}}
    out = []
    for k in keys:
        c = claims[k]
        d, cal = default[k].value, calibrated[k].value
        region = [cal] + [o[k].value for o in others if k in o]
        ok_def, ok_cal = c.agrees(d), c.agrees(cal)
        anywhere = any(c.agrees(v) for v in region)
        klass = ("reproduced" if ok_def and anywhere else "explained" if anywhere
                 else "contradiction")
        note = ""
        if klass == "contradiction":
            note = _numeric_evidence(c, region) if c.kind != "bool" else \
                _stability_evidence(c, scenarios, f.values, evidence, threads)
            verdict_keys = [f"{rk[0]}.{rk[1].lower()}_stable" for rk in c.runs
                            if len(rk) == 2 and c.kind != "bool"]
            fallen = [k for k in verdict_keys if k in calibrated
                      and calibrated[k].value is False]
            if fallen:
                note += f"; a run falls ({', '.join(fallen)}): over the common span only"
            if ok_def:
                note += "; reproduced under the defaults, but by no setting that fits the " \
                        "fitted rows"
        elif not ok_cal:
            note = "agrees at another point of the fitted region, not at the calibrated one"
        out.append(Classification(k, c.label or k, c.paper, d, cal, klass, k in f.rows,
                           ok_def != ok_cal, note))
    evidence["runs"] = ev.n_runs + evidence["runs"]
    ev.close()
    return out, evidence


def _numeric_evidence(c: Claim, region: list) -> str:
    vals = [abs(v) for v in region if v is not None]
    if not vals:
        return f"never happens at the {len(region)} evaluated points of the fitted region"
    missing = len(region) - len(vals)
    return (f"ours between {min(vals):.3g} and {max(vals):.3g} over the {len(region)} "
            f"evaluated points of the fitted region (paper {c.paper:g})"
            + (f"; undefined at {missing} of them" if missing else ""))


def _stability_evidence(c: Claim, scenarios: dict[int, Scenario], values: dict[str, float],
                        evidence: dict, threads: int) -> str:
    n, ctrl = c.runs[0]
    sc = scenarios[n]
    scan = stability_scan(sc, ctrl, values, threads)
    evidence["scans"][c.key] = scan
    evidence["runs"] += scan["runs"]
    want = "upright" if c.paper else "fell"
    text = (f"{ctrl} {'fell' if c.paper else 'stayed upright'} in "
            f"{scan['fell'] if c.paper else scan['upright']} of {scan['runs']} runs over "
            f"Ts {scan['Ts'][0]:g}-{scan['Ts'][-1]:g} s, initial state x "
            f"{scan['x0_scales'][0]:g}...{scan['x0_scales'][-1]:g}, delta amplitude "
            f"{scan['delta_amplitudes'][0]:g}-{scan['delta_amplitudes'][-1]:g} rad "
            f"({scan[want]} {want})")
    if ctrl == "SMC":
        poles = [linear_growth(sc, ctrl, T) for T in scan["Ts"]]
        evidence["poles"][c.key] = poles
        lo = min(p["growth_per_s"] for p in poles)
        if c.paper and lo > 0:
            text += (f"; the linearised closed loop has a pole outside the unit circle at "
                     f"every Ts scanned (growth {lo:.3g}-"
                     f"{max(p['growth_per_s'] for p in poles):.3g} /s): any initial tilt "
                     f"off the stable manifold grows by e^({lo:.3g} t), and pitch does not "
                     "depend on the yaw reference")
    return text
