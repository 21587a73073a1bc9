"""Figures: the paper's Figs 16-29 recreated from our runs, and the audit's figures.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (no
backend is chosen, no global state), so a notebook shows it and the CLI saves it
(:func:`sbr_codegen.report.files.save_figure`). The figures of `reproduce` and `simulate`
have fixed margins (the ones tight_layout finds for them): no layout pass before the one
draw that saving does.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from sbr_codegen.runtime.sim import Run

COLORS = {"ESMC": "tab:blue", "SMC": "tab:red"}
#: Values are drawn clipped to +-DRAWABLE: matplotlib cannot place ticks on a range near
#: the float limit (a run may carry such values up to the step it fell).
DRAWABLE = 1e300


#: Lines of more points are drawn from their extrema per bin (:func:`decimate`): 2,000
#: bins a line, over twice the pixel columns of the widest panel at the dpi figures are
#: saved with (757 px: 8 in x 0.86 x 110 dpi), so every pixel column holds whole bins.
DISPLAY_BINS = 2000


def _drawable(a) -> np.ndarray:
    return np.clip(np.asarray(a, dtype=float), -DRAWABLE, DRAWABLE)


def decimate(x: np.ndarray, y: np.ndarray, bins: int | None = DISPLAY_BINS
             ) -> tuple[np.ndarray, np.ndarray]:
    """The points of a line worth drawing: per bin of consecutive samples its first, last,
    smallest and largest (in their order), so every extremum and every vertical extent of
    the line within a bin is kept.

    Parameters
    ----------
    x, y : ndarray
        The line (same length; x increasing).
    bins : int or None
        Bins of equal sample counts; None (or a line of at most 4 points a bin): every
        point.

    Returns
    -------
    (ndarray, ndarray)
        The kept points, in order (at most 4 a bin).
    """
    x, y = np.asarray(x), np.asarray(y)
    n = len(y)
    if bins is None or n <= 4 * bins:
        return x, y
    k = -(-n // bins)  # samples a bin (the last bin may be shorter)
    padded = np.concatenate([y, np.full(bins * k - n, y[-1])]).reshape(bins, k)
    start = np.arange(bins) * k
    keep = np.concatenate([start, start + k - 1, start + padded.argmin(axis=1),
                           start + padded.argmax(axis=1)])  # (argmin/argmax: a NaN first)
    keep = np.unique(np.minimum(keep, n - 1))
    return x[keep], y[keep]


class CaseFigure:
    """The case figure (Figs 18-27), its axes built once and redrawn for each case: a
    process that draws several cases reuses the axes, their ticks and text layouts (about
    40 % of a figure's cost); the drawing equals a new figure's pixel for pixel
    (``tests/test_figures.py``)."""

    PANELS = (("theta_P [rad]", 0), ("delta [rad]", 4), ("x_wm [m]", 2),
              ("x_wm_dot [m/s]", 3), ("v_theta [V]", None))

    def __init__(self) -> None:
        self.fig = Figure(figsize=(8, 11))
        self.axes = self.fig.subplots(5, 1, sharex=True)
        for ax, (ylabel, _) in zip(self.axes, self.PANELS, strict=True):
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
        self.axes[-1].set_xlabel("t [s]")
        for ax in self.axes[:-1]:  # no x label to place: fixed, so no draw lays them out
            ax.xaxis.set_label_coords(0.5, 0.0)
        self.fig.subplots_adjust(left=0.12, right=0.98, bottom=0.055, top=0.955, hspace=0.14)

    def draw(self, runs: dict[str, Run], title: str, bins: int | None = DISPLAY_BINS
             ) -> Figure:
        """theta_P, delta vs delta_d, x_wm, x_wm_dot and v_theta of ``runs`` (ESMC vs SMC),
        replacing the previous case's lines; each line drawn from its extrema per bin
        (:func:`decimate`; ``bins=None``: every sample)."""
        axes = self.axes
        for ax in axes:
            for artist in [*ax.lines, *([ax.get_legend()] if ax.get_legend() else [])]:
                artist.remove()
            ax.set_prop_cycle(None)  # the colours of a new figure
        for name, run in runs.items():
            label = name + (f" (fell at {run.fell_at:.3f} s)" if run.fell_at else "")
            for ax, (_, col) in zip(axes[:4], self.PANELS[:4], strict=True):
                ax.plot(*decimate(_drawable(run.t), _drawable(run.x[:, col]), bins),
                        color=COLORS.get(name), lw=1, label=label)
            axes[4].plot(*decimate(_drawable(run.t[:-1]), _drawable(run.u[:, 0]), bins),
                         color=COLORS.get(name), lw=1, label=label)
        first = next(iter(runs.values()))
        axes[1].plot(*decimate(_drawable(first.t[:-1]), _drawable(first.ref[:, 3]), bins),
                     "k--", lw=0.8, label="delta_d")
        for ax in axes:  # the limits of these lines only
            ax.relim()
            ax.autoscale_view()
        axes[0].legend(loc="upper right", fontsize=8)
        axes[1].legend(loc="upper right", fontsize=8)
        self.fig.suptitle(title, parse_math=False)  # a scenario's title is text, not TeX
        return self.fig


def case_figure(runs: dict[str, Run], title: str, bins: int | None = DISPLAY_BINS) -> Figure:
    """theta_P, delta vs delta_d, x_wm, x_wm_dot and v_theta, ESMC vs SMC (Figs 18-27), on
    a new :class:`CaseFigure`; each line drawn from its extrema per bin (:func:`decimate`;
    ``bins=None``: every sample)."""
    return CaseFigure().draw(runs, title, bins)


def ekf_figure(run: Run, truth: tuple[float, float], title: str, t_max: float = 5.0,
               bins: int | None = DISPLAY_BINS) -> Figure:
    """EKF estimates of M_R and L_r against the truth (Figs 16-17), each drawn from its
    extrema per bin (:func:`decimate`; ``bins=None``: every sample)."""
    fig = Figure(figsize=(7, 6))
    axes = fig.subplots(2, 1, sharex=True)
    keep = run.t <= t_max
    for ax, k, label, unit in ((axes[0], 0, "M_R", "kg"), (axes[1], 1, "L_r", "m")):
        ax.plot(*decimate(_drawable(run.t[keep]), _drawable(run.estimate[keep, k]), bins),
                label=f"EKF estimate of {label}")
        ax.axhline(float(_drawable(truth[k])), color="k", ls="--", lw=0.8, label="true value")
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    fig.suptitle(title, parse_math=False)
    fig.subplots_adjust(left=0.11, right=0.98, bottom=0.1, top=0.92, hspace=0.1)
    return fig


def rider_figure(geometry: dict) -> Figure:
    """Fig 28: L and J_r for +10 % steps of L_r and of M_R from the nominal rider."""
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    pct = 100 * np.asarray(geometry["steps"])
    curves = ((geometry["L_vs_L_r"], geometry["J_r_vs_L_r"], "L_r"),
              (geometry["L_vs_M_R"], geometry["J_r_vs_M_R"], "M_R"))
    for ax, (L, Jr, what) in zip(axes, curves, strict=True):
        # two y-axes: each line, its axis label and its ticks share one colour, and one
        # legend names both lines
        lines = ax.plot(pct, L, "o-", color="tab:blue",
                        label="L: axle to the COG, Eq 27 [m] (left)")
        ax2 = ax.twinx()
        lines += ax2.plot(pct, Jr, "s-", color="tab:orange",
                          label="J_r: the rider as a rod, Eq 26 [kg m^2] (right)")
        ax.set_xlabel(f"increase of {what} over nominal [%]")
        for axis, line, label in ((ax, lines[0], "L [m]"), (ax2, lines[1], "J_r [kg m^2]")):
            axis.set_ylabel(label, color=line.get_color())
            axis.tick_params(axis="y", colors=line.get_color())
        ax.legend(handles=lines, loc="upper left", fontsize=8)
        ax.grid(alpha=0.3)
        ax.set_title(f"steps of {what}", y=1.0)  # y given: where it goes, without a search
    fig.suptitle("Fig 28: L and J_r for +10 % steps of L_r and of M_R from the nominal rider")
    fig.subplots_adjust(left=0.07, right=0.93, bottom=0.15, top=0.84, wspace=0.37)
    return fig


def sweep_figure(mr: np.ndarray, lr: np.ndarray, res: dict[str, np.ndarray]) -> Figure:
    """Heatmaps over (M_R, L_r): fell, settling time, max |v_theta|; one column per
    controller (SMC, ESMC, ...)."""
    rows = [("fell", "fell (1) / upright (0)"), ("settling_time", "settling time [s]"),
            ("max_abs_v_theta", "max |v_theta| [V]")]
    ctrls = sorted((k.removesuffix("_fell") for k in res if k.endswith("_fell")),
                   key=lambda c: (c != "SMC", c != "ESMC"))
    fig = Figure(figsize=(5 * len(ctrls), 11))
    axes = fig.subplots(len(rows), len(ctrls), sharex=True, sharey=True, squeeze=False)
    lr_edges, mr_edges = _drawable(_edges(lr)), _drawable(_edges(mr))  # may be non-uniform
    for j, ctrl in enumerate(ctrls):
        for i, (key, label) in enumerate(rows):
            data = res[f"{ctrl}_{key}"].astype(float)
            if key == "max_abs_v_theta":
                data = np.log10(np.maximum(data, 1e-3))
                label = "log10 " + label
            ax = axes[i, j]
            limits = {"vmin": 0.0, "vmax": 1.0} if key == "fell" else {}
            im = ax.pcolormesh(lr_edges, mr_edges, data, cmap="viridis", **limits)
            fig.colorbar(im, ax=ax, label=label)
            ax.set_title(f"{ctrl}: {key}" + (" (blank: fell or never settled)"
                                             if key == "settling_time" else ""))
            ax.set_xlabel("L_r [m]")
            ax.set_ylabel("M_R [kg]")
    fig.subplots_adjust(left=0.075, right=0.945, bottom=0.055, top=0.965, wspace=0.15,
                        hspace=0.21)
    return fig


def boundary_figure(mr: np.ndarray, lr: np.ndarray, res: dict[str, np.ndarray]) -> Figure:
    """Fig 29 from a bisection (:func:`sbr_codegen.studies.reproduce.boundary.locate`): per
    controller (SMC, ESMC, ...) the map of where it fell, each run marked (dot: upright,
    cross: fell); the unmarked cells are bracketed by the runs on their L_r line."""
    ctrls = sorted((k.removesuffix("_fell") for k in res if k.endswith("_fell")),
                   key=lambda c: (c != "SMC", c != "ESMC"))
    fig = Figure(figsize=(5 * len(ctrls), 4.4))
    axes = fig.subplots(1, len(ctrls), sharex=True, sharey=True, squeeze=False)[0]
    lr_edges, mr_edges = _drawable(_edges(lr)), _drawable(_edges(mr))  # may be non-uniform
    L, M = np.meshgrid(lr, mr)
    for ax, ctrl in zip(axes, ctrls, strict=True):
        fell, ran = res[f"{ctrl}_fell"].astype(bool), res[f"{ctrl}_ran"].astype(bool)
        im = ax.pcolormesh(lr_edges, mr_edges, fell.astype(float), cmap="viridis", vmin=0.0,
                           vmax=1.0)
        fig.colorbar(im, ax=ax, label="fell (1) / upright (0)")
        for mask, marker, label in ((ran & ~fell, "o", "run: upright"),
                                    (ran & fell, "x", "run: fell")):
            ax.plot(L[mask], M[mask], marker, color="w", mec="k", ms=5, ls="none", label=label)
        ax.set_title(f"{ctrl}: fell ({int(ran.sum())} runs of {fell.size} points)",
                     y=1.0)  # y given: where matplotlib would put it, without its search
        ax.set_xlabel("L_r [m]")
        ax.set_ylabel("M_R [kg]")
    axes[0].legend(loc="lower left", fontsize=7)
    fig.subplots_adjust(left=0.075, right=0.945, bottom=0.12, top=0.92, wspace=0.15)
    return fig


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around grid centres (midpoints; half a step beyond the ends)."""
    c = np.asarray(centres, float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = (c[1:] + c[:-1]) / 2
    return np.r_[c[0] - (mid[0] - c[0]), mid, c[-1] + (c[-1] - mid[-1])]


# ------------------------------------------------------------------------------ audit
def pole_figure(sweep: dict) -> Figure:
    """Unstable pole of A against M_R (a few L_r) and L_r (a few M_R), both models."""
    fig = Figure(figsize=(11, 4.2))
    axes = fig.subplots(1, 2)
    style = {"paper": "-", "lagrangian": "--"}
    for ax, key, grid, fixed, unit in ((axes[0], "vs_M_R", sweep["M_R"], "L_r", "m"),
                                       (axes[1], "vs_L_r", sweep["L_r"], "M_R", "kg")):
        for k, ((model, value), curve) in enumerate(sweep[key].items()):
            ax.plot(grid, curve, style[model], color=f"C{k % 3}",
                    label=f"{model}, {fixed} = {value:g} {unit}")
        ax.set_xlabel("M_R [kg]" if key == "vs_M_R" else "L_r [m]")
        ax.set_ylabel("unstable pole [1/s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Largest real eigenvalue of A = df/dx at the upright (generated Jacobians)")
    fig.tight_layout()
    return fig


def large_angle_figure(curves: dict) -> Figure:
    """theta_p_ddot and its voltage gain against theta_p; yaw gain against delta."""
    fig = Figure(figsize=(14, 4.2))
    axes = fig.subplots(1, 3)
    pitch, yaw = curves["pitch"], curves["yaw"]
    panels = ((axes[0], pitch, curves["theta_p"], "theta_p_ddot(u=0)", "theta_p [rad]",
               ("paper", "lagrangian", "paper_lagrangian_inertia"), "[rad/s^2]"),
              (axes[1], pitch, curves["theta_p"], "dtheta_p_ddot/dv_theta", "theta_p [rad]",
               ("paper", "lagrangian", "paper_lagrangian_inertia",
                "paper_lagrangian_inertia_no_sin2"), "[rad/s^2 per V]"),
              (axes[2], yaw, curves["delta"], "ddelta_ddot/dv_delta", "delta [rad]",
               ("paper", "lagrangian", "paper_J_delta_cos2"), "[rad/s^2 per V]"))
    for ax, values, grid, q, xlabel, names, unit in panels:
        for k, name in enumerate(names):
            ax.plot(grid, [v[name][q] for v in values], ("-", "--", ":", "-.")[k], label=name)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"{q} {unit}")
        ax.set_title(q, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Nominal rider, rate {curves['rate']:g} rad/s; variants: the paper's model "
                 "with a cause removed")
    fig.tight_layout()
    return fig
