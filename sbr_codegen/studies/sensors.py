"""The paper's cases with a robot's sensors (`reproduce --sensors NAME`): which verdicts
survive when the EKF reads gyros, an accelerometer and encoders instead of the exact state,
and how its rider estimate converges beside the full state's. Data only, nothing written.

Each case runs again with ``[sensors] sensor_set = NAME`` (the scenario's sensor settings:
noise, bias, counts, delay; the controllers then act on the EKF's estimate), ESMC and SMC,
and every claim's verdict is set beside the full-state one: *kept* (reproduced both ways),
*lost* (reproduced with the full state only), *gained*, or *neither*.
"""

from __future__ import annotations

import dataclasses

from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.studies.claims import PAIR
from sbr_codegen.studies.reproduce.cases import CaseResult, run_scenario

#: How a claim fares with the sensors, by (reproduced with the full state, with sensors).
FATE = {(True, True): "kept", (True, False): "lost", (False, True): "gained",
        (False, False): "neither"}
#: The EKF convergence figures set side by side (cases.ekf_convergence's keys).
EKF_FIGURES = ("fraction_at_0.5s", "time_within_1pct", "final_error")


def with_sensors(scenarios: dict[int, Scenario], name: str) -> dict[int, Scenario]:
    """The cases with the sensor set ``name``, ESMC and SMC.

    Parameters
    ----------
    scenarios : dict of int to Scenario
        The cases (their own sensor settings are kept, the set replaced).
    name : str
        A sensor set.

    Returns
    -------
    dict of int to Scenario
        The same cases reading that set.
    """
    return {n: sc.with_changes(f"--sensors {name}", sensor_set=name, controllers=list(PAIR))
            for n, sc in scenarios.items()}


def rerun(sensed: dict[int, Scenario]) -> dict:
    """The cases again with their sensor set (:func:`with_sensors`'s scenarios).

    Parameters
    ----------
    sensed : dict of int to Scenario
        The cases reading one sensor set.

    Returns
    -------
    dict
        ``sensor_set``, ``settings`` (the ``[sensors]`` and ``[actuators]`` of the first
        case) and ``cases`` (case -> :class:`CaseResult`).
    """
    first = next(iter(sensed.values()))
    settings = {"sensors": dataclasses.asdict(first.sensors),
                "actuators": dataclasses.asdict(first.actuators)}
    return {"sensor_set": first.sensors.sensor_set, "settings": settings,
            "cases": {n: run_scenario(sc)[1] for n, sc in sensed.items()}}


def survival(full: dict[int, CaseResult], sensed: dict[int, CaseResult]) -> dict:
    """Each claim's fate with the sensors, per case, and the counts.

    Parameters
    ----------
    full : dict of int to CaseResult
        The cases with the full state.
    sensed : dict of int to CaseResult
        The same cases with the sensors.

    Returns
    -------
    dict
        ``cases``: case -> claim -> fate (:data:`FATE`); ``counts``: fate -> how many
        claims over every case; ``ekf``: case -> rider quantity -> figure -> (full state,
        sensors) of ESMC's estimate (:data:`EKF_FIGURES`).
    """
    fates: dict[int, dict[str, str]] = {}
    counts = dict.fromkeys(FATE.values(), 0)
    ekf: dict[int, dict] = {}
    for n, res in full.items():
        other = sensed[n]
        fates[n] = {k: FATE[v.reproduced, other.verdicts[k].reproduced]
                    for k, v in res.verdicts.items() if k in other.verdicts}
        for fate in fates[n].values():
            counts[fate] += 1
        if res.ekf and other.ekf:
            ekf[n] = {q: {f: (res.ekf[q].get(f), other.ekf[q].get(f)) for f in EKF_FIGURES}
                      for q in res.ekf}
    return {"cases": fates, "counts": counts, "ekf": ekf}


def to_json(rerun_result: dict, full: dict[int, CaseResult]) -> dict:
    """The ``sensors`` entry of ``summary.json``: the rerun's cases and the survival.

    Parameters
    ----------
    rerun_result : dict
        :func:`rerun`'s result.
    full : dict of int to CaseResult
        The full-state cases.

    Returns
    -------
    dict
        Strict-JSON-ready: cases keyed by their number as a string.
    """
    s = survival(full, rerun_result["cases"])
    return {"sensor_set": rerun_result["sensor_set"], "settings": rerun_result["settings"],
            "cases": {str(n): r.to_json() for n, r in rerun_result["cases"].items()},
            "survival": {"counts": s["counts"],
                         "cases": {str(n): f for n, f in s["cases"].items()},
                         "ekf": {str(n): {q: {f: list(v) for f, v in e.items()}
                                          for q, e in d.items()} for n, d in s["ekf"].items()}}}
