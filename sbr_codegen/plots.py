"""Figures (PNG, written atomically): the paper's Figs 16-28 recreated from our runs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sbr_codegen import atomic  # noqa: E402
from sbr_codegen.sim import Run  # noqa: E402

COLORS = {"ESMC": "tab:blue", "SMC": "tab:red"}


def _save(fig, path: Path) -> None:
    atomic.write_with(path, lambda p: fig.savefig(p, dpi=110, format="png"))
    plt.close(fig)


def case_figure(runs: dict[str, Run], title: str, path: Path) -> None:
    """theta_P, delta vs delta_d, x_wm, x_wm_dot and v_theta, ESMC vs SMC (Figs 18-27)."""
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    panels = [("theta_P [rad]", 0), ("delta [rad]", 4), ("x_wm [m]", 2), ("x_wm_dot [m/s]", 3)]
    for name, run in runs.items():
        label = name + (f" (fell at {run.fell_at:.3f} s)" if run.fell_at else "")
        for ax, (_, col) in zip(axes, panels, strict=False):
            ax.plot(run.t, run.x[:, col], color=COLORS[name], lw=1, label=label)
        axes[4].plot(run.t[:-1], run.u[:, 0], color=COLORS[name], lw=1, label=label)
    first = next(iter(runs.values()))
    axes[1].plot(first.t[:-1], first.ref[:, 3], "k--", lw=0.8, label="delta_d")
    for ax, (ylabel, _) in zip(axes, [*panels, ("v_theta [V]", None)], strict=True):
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def ekf_figure(run: Run, truth: tuple[float, float], title: str, path: Path,
               t_max: float = 5.0) -> None:
    """EKF estimates of M_R and L_r against the truth (Figs 16-17)."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    keep = run.t <= t_max
    for ax, k, label, unit in ((axes[0], 0, "M_R", "kg"), (axes[1], 1, "L_r", "m")):
        ax.plot(run.t[keep], run.estimate[keep, k], label=f"EKF estimate of {label}")
        ax.axhline(truth[k], color="k", ls="--", lw=0.8, label="true value")
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def rider_figure(steps: np.ndarray, L_vs_Lr, Jr_vs_Lr, L_vs_MR, Jr_vs_MR, path: Path) -> None:
    """Fig 28: L and J_r for +10 % steps of L_r and of M_R from 1.8 m, 80 kg."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    pct = 100 * steps
    for ax, (L, Jr, what) in zip(axes, ((L_vs_Lr, Jr_vs_Lr, "L_r"), (L_vs_MR, Jr_vs_MR, "M_R")),
                                  strict=True):
        ax.plot(pct, L, "o-", label="L [m]")
        ax2 = ax.twinx()
        ax2.plot(pct, Jr, "s-", color="tab:orange", label="J_r [kg m^2]")
        ax.set_xlabel(f"increase of {what} over nominal [%]")
        ax.set_ylabel("L [m]")
        ax2.set_ylabel("J_r [kg m^2]")
        ax.grid(alpha=0.3)
        ax.set_title(f"steps of {what}")
    fig.tight_layout()
    _save(fig, path)


def sweep_figure(mr: np.ndarray, lr: np.ndarray, res: dict[str, np.ndarray], path: Path) -> None:
    """Heatmaps over (M_R, L_r): fell, settling time, max |v_theta|; SMC and ESMC side by side."""
    rows = [("fell", "fell (1) / upright (0)"), ("settling_time", "settling time [s]"),
            ("max_abs_v_theta", "max |v_theta| [V]")]
    fig, axes = plt.subplots(len(rows), 2, figsize=(10, 11), sharex=True, sharey=True)
    lr_edges, mr_edges = _edges(lr), _edges(mr)  # grids may be non-uniform
    for j, ctrl in enumerate(("SMC", "ESMC")):
        for i, (key, label) in enumerate(rows):
            data = res[f"{ctrl}_{key}"].astype(float)
            if key == "max_abs_v_theta":
                data = np.log10(np.maximum(data, 1e-3))
                label = "log10 " + label
            ax = axes[i, j]
            limits = {"vmin": 0.0, "vmax": 1.0} if key == "fell" else {}
            im = ax.pcolormesh(lr_edges, mr_edges, data, cmap="viridis", **limits)
            fig.colorbar(im, ax=ax, label=label)
            ax.set_title(f"{ctrl}: {key}")
            ax.set_xlabel("L_r [m]")
            ax.set_ylabel("M_R [kg]")
    fig.tight_layout()
    _save(fig, path)


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around grid centres (midpoints; half a step beyond the ends)."""
    c = np.asarray(centres, float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = (c[1:] + c[:-1]) / 2
    return np.r_[c[0] - (mid[0] - c[0]), mid, c[-1] + (c[-1] - mid[-1])]
