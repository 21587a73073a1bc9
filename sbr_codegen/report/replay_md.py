"""``replay``'s outputs: replay.md, its JSON, the figures and identified.toml.

identified.toml is an overlay of defaults.toml (``simulate``, ``reproduce``, ``export``
``--defaults``): the fitted robot constants under ``[robot]``. A rider is not a setting
an overlay may carry (it is a scenario's ``[rider]``), so its estimate is a comment there.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from sbr_codegen.report.plots import DISPLAY_BINS, _drawable, decimate
from sbr_codegen.runtime.manifest import ESTIMATED_NAMES, MANIFEST, PARAM_NAMES
from sbr_codegen.runtime.sensors import sensor_set
from sbr_codegen.studies.identify import IDENTIFIED, UNDETERMINED, Information
from sbr_codegen.studies.replay import ALPHA, LAGS, Replay


def _num(v: float) -> float | None:
    """A finite number, or None (strict JSON)."""
    return float(v) if math.isfinite(v) else None


def _g(v: float) -> str:
    return f"{v:.6g}" if math.isfinite(v) else "—"


def _information_json(info: Information) -> dict:
    return {"names": list(info.names),
            "values": [_num(v) for v in info.values],
            "standard_errors": [_num(s) for s in info.se],
            "identified": {n: info.identified(n) for n in info.names},
            "correlation": info.correlation.tolist(),
            "undeterminable": [{"components": d.components, "standard_error": _num(d.se)}
                               for d in info.undeterminable],
            "residual_scale": _num(info.scale), "residuals": info.residuals}


def _final(r: Replay) -> dict[str, tuple[float, float]]:
    k = r.ekf.rows - 1
    return {n: (float(r.ekf.xa[k, r.ekf.names.index(n)]),
                float(2 * math.sqrt(r.ekf.var[k, r.ekf.names.index(n)])))
            for n in ESTIMATED_NAMES}


def to_json(r: Replay) -> dict:
    """The replay as strict JSON.

    Parameters
    ----------
    r : Replay
        The replay.

    Returns
    -------
    dict
        Log, EKF's final rider with 2-sigma, whiteness, information, advice, fit.
    """
    log = r.log
    out = {"log": {"source": log.source, "sensors": log.sensors, "rows": len(log.t),
                   "duration": float(log.t[-1] - log.t[0]),
                   "lost_readings": int((~log.valid).sum()), "rows_replayed": r.ekf.rows},
           "ekf": {n: {"estimate": _num(v), "two_sigma": _num(b)}
                   for n, (v, b) in _final(r).items()},
           "motion_rms": {k: _num(v) for k, v in r.motion.items()},
           "whiteness": [{"channel": c.name, "used": c.used, "mean_square": _num(c.mean_square),
                          "ljung_box": _num(c.ljung_box), "p_value": _num(c.p_value),
                          "white": c.white} for c in r.whiteness],
           "information": _information_json(r.information), "advice": list(r.advice),
           "fit": None}
    if r.fit:
        out["fit"] = {"start": [float(v) for v in r.fit.start], "passes": r.fit.passes,
                      "converged": r.fit.converged}
    return out


def markdown(r: Replay) -> str:
    """replay.md.

    Parameters
    ----------
    r : Replay
        The replay.

    Returns
    -------
    str
        The report.
    """
    log, j = r.log, to_json(r)
    lines = [f"# Replay of {log.source}", "",
             f"{len(log.t)} rows over {j['log']['duration']:.6g} s, sensor set "
             f"`{log.sensors}`, {j['log']['lost_readings']} readings lost"
             + ("" if r.ekf.rows == len(log.t) else
                f"; the EKF's estimate became non-finite at row {r.ekf.rows + 2}") + ".", "",
             "## The rider, by the EKF (final estimate, 2 sigma)", "",
             "| constant | estimate | 2 sigma |", "|---|---|---|"]
    lines += [f"| {n} | {v:.6g} | {b:.3g} |" for n, (v, b) in _final(r).items()]
    lines += ["", f"## Innovations (normalised; Ljung-Box over {LAGS} lags, white when "
              f"p >= {ALPHA:g})", "", "| channel | used | mean e^2 | Ljung-Box | p | white |",
              "|---|---|---|---|---|---|"]
    lines += [f"| {c.name} | {c.used} | {c.mean_square:.4g} | {c.ljung_box:.4g} | "
              f"{c.p_value:.3g} | {'yes' if c.white else 'no'} |" for c in r.whiteness]
    info = r.information
    title = "The batch fit" if r.fit else \
        "What the log determines of the rider (at the EKF's estimate)"
    lines += ["", f"## {title}", "",
              f"Identified: standard error at most {IDENTIFIED:g} of the value; "
              f"undeterminable: a direction whose standard error exceeds {UNDETERMINED:g} "
              f"(relative). Residual scale s = {info.scale:.4g} over {info.residuals} "
              "whitened innovations.", "",
              "| constant | " + ("start | " if r.fit else "") + "value | standard error | "
              "identified |", "|---|" + ("---|" if r.fit else "") + "---|---|---|"]
    for i, n in enumerate(info.names):
        start = f"{r.fit.start[i]:.6g} | " if r.fit else ""
        lines.append(f"| {n} | {start}{info.values[i]:.6g} | {_g(info.se[i])} | "
                     f"{'yes' if info.identified(n) else 'no'} |")
    if len(info.names) > 1:
        lines += ["", "Correlation:", "", "| | " + " | ".join(info.names) + " |",
                  "|---|" + "---|" * len(info.names)]
        lines += [f"| {n} | " + " | ".join(f"{c:.3f}" for c in row) + " |"
                  for n, row in zip(info.names, info.correlation, strict=True)]
    for d in info.undeterminable:
        comp = ", ".join(f"{v:+.3f} {n}" for n, v in d.components.items() if abs(v) > 1e-3)
        lines.append(f"\nUndeterminable direction (relative): {comp}; standard error "
                     f"{_g(d.se)}.")
    if r.advice:
        lines += ["", "## Excitation", ""] + [f"- {a[0].upper()}{a[1:]}." for a in r.advice]
    return "\n".join(lines) + "\n"


def identified_toml(r: Replay) -> str:
    """identified.toml (module docstring).

    Parameters
    ----------
    r : Replay
        The replay.

    Returns
    -------
    str
        The overlay's text.
    """
    info = r.information
    out = [f"# Identified by sbr-codegen replay from {r.log.source}.",
           "# An overlay of defaults.toml: simulate / reproduce / export --defaults FILE.",
           "[robot]"]
    for i, n in enumerate(info.names):
        if n in ESTIMATED_NAMES or not r.fit:
            continue
        flag = "" if info.identified(n) else "  # not identified by this log"
        out.append(f"{n} = {float(info.values[i])!r}  # standard error {_g(info.se[i])}{flag}")
    rider = {n: info.values[info.names.index(n)] for n in ESTIMATED_NAMES if n in info.names}
    if rider:
        out.append("# The rider (a scenario's [rider], not an overlay's): " + ", ".join(
            f"{n} = {v:.6g}" for n, v in rider.items()))
    return "\n".join(out) + "\n"


def estimates_figure(r: Replay) -> Figure:
    """M_R and L_r over time with their 2-sigma bands.

    Parameters
    ----------
    r : Replay
        The replay.

    Returns
    -------
    Figure
        Two panels.
    """
    fig = Figure(figsize=(8, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    t = r.log.t[:r.ekf.rows]
    for ax, n in zip(axes, ESTIMATED_NAMES, strict=True):
        i = r.ekf.names.index(n)
        v, b = _drawable(r.ekf.xa[:, i]), _drawable(2 * np.sqrt(r.ekf.var[:, i]))
        k = -(-len(t) // (4 * DISPLAY_BINS))  # the band is smooth: every k-th sample
        ax.fill_between(t[::k], (v - b)[::k], (v + b)[::k], color="tab:blue", alpha=0.25,
                        lw=0, label="2 sigma")
        ax.plot(*decimate(t, v), color="tab:blue", lw=1, label=f"{n} estimate")
        ax.set_ylabel(f"{n} [{MANIFEST['units'][PARAM_NAMES.index(n)]}]")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"EKF over {r.log.source}")
    return fig


def channels_figure(r: Replay) -> Figure:
    """Each channel measured against the EKF's prediction.

    Parameters
    ----------
    r : Replay
        The replay.

    Returns
    -------
    Figure
        One panel per channel.
    """
    s = sensor_set(r.log.sensors)
    names = s.channels
    fig = Figure(figsize=(8, 1.8 * len(names) + 1))
    axes = np.atleast_1d(fig.subplots(len(names), 1, sharex=True))
    t, pred = r.log.t[:r.ekf.rows], r.predicted
    for j, (ax, n) in enumerate(zip(axes, names, strict=True)):
        ax.plot(*decimate(t, _drawable(r.ekf.z[:, j])), color="0.6", lw=0.8, label="measured")
        ax.plot(*decimate(t, _drawable(pred[:, j])), color="tab:red", lw=0.8,
                label="predicted")
        ax.set_ylabel(f"{n} [{s.units[j]}]", fontsize=8)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    return fig
