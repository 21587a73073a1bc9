"""An animation of runs: the robot seen from the side and from above, over time.

Side view: the wheel (radius R, with a spoke turning as x_wm / R), the chassis (a rod of
height h) and the rider (a rod of length L_r, COG at c_R L_r, Eq 27), both pivoting on
the axle by theta_p. Top view: the axle (track D) and wheels at the integrated planar
position, heading delta, with the path so far. Built on a :class:`~matplotlib.figure.Figure`
without pyplot (no backend chosen): ``animate`` returns a
:class:`matplotlib.animation.FuncAnimation` for a notebook (``.to_jshtml()``), and
``save_gif`` writes it with Pillow (a matplotlib dependency), atomically.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from sbr_codegen import atomic
from sbr_codegen.runtime.manifest import NOMINAL, PARAM_NAMES, STATE_NAMES
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.runtime.sim import Run

COLORS = {"ESMC": "tab:blue", "SMC": "tab:red"}
#: `reproduce`'s case1.gif, the report's one setting of the animation: at most 8 s at 8
#: frames per second, i.e. at most 65 frames (64 for case 1: up to a second after SMC falls
#: at 6.92 s). 8 fps is the slowest rate at which the fall still reads as motion (it
#: takes about half a second); the frame count is what the GIF costs (about 12 ms a frame
#: drawn by write_gif, a quarter of `reproduce`'s figure time before write_gif).
CASE_GIF_SECONDS, CASE_GIF_FPS = 8.0, 8.0
SIZE = (3.0, 4.4)  # inches per column of the animation
TH, XW, XWD, DE = (STATE_NAMES.index(n) for n in ("theta_p", "x_wm", "x_wm_dot", "delta"))


def frame_times(runs: dict[str, Run], fps: float, t_max: float | None = None) -> np.ndarray:
    """The frame instants: 0, 1/fps, ... up to the longest run's end (or t_max)."""
    end = max(float(r.t[-1]) for r in runs.values())
    end = end if t_max is None else min(end, t_max)
    return np.arange(int(np.floor(end * fps + 1e-9)) + 1) / fps


def planar_path(run: Run) -> np.ndarray:
    """(n+1, 2) position on the ground: d(X, Y)/dt = x_wm_dot (cos delta, sin delta)."""
    v, heading = run.x[:, XWD], run.x[:, DE]
    vel = np.c_[v * np.cos(heading), v * np.sin(heading)]
    steps = (vel[1:] + vel[:-1]) / 2 * np.diff(run.t)[:, None]  # trapezoid rule
    return np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])


def animate(runs: Run | dict[str, Run], p: np.ndarray | None = None, fps: float = 10.0,
            t_max: float | None = None, size: tuple[float, float] = SIZE
            ) -> FuncAnimation:
    """Side and top view of each run (one column per run) at ``fps`` frames per second.

    ``p``: the plant's parameters (default nominal) for R, h, D, L_r and c_R; ``size``:
    inches per column. Every column has the same scale; the side view follows the wheel.
    A run that fell stays at its last (fallen) state.
    """
    fig, update, n_frames = _scene(runs, p, fps, t_max, size)
    return FuncAnimation(fig, update, frames=n_frames, interval=1000 / fps, blit=False)


def _scene(runs: Run | dict[str, Run], p: np.ndarray | None, fps: float, t_max: float | None,
           size: tuple[float, float]) -> tuple[Figure, Callable[[int], list], int]:
    """The figure of :func:`animate`, the function that moves it to frame i, and the
    number of frames."""
    runs = {runs.controller: runs} if isinstance(runs, Run) else dict(runs)
    p = NOMINAL if p is None else np.asarray(p, dtype=float)
    geometry = {n: float(p[PARAM_NAMES.index(n)]) for n in ("R", "h", "D", "L_r", "c_R")}
    times = frame_times(runs, fps, t_max)
    paths = {name: planar_path(run) for name, run in runs.items()}
    shown = {name: run.t <= times[-1] + 1e-12 for name, run in runs.items()}
    span = max(np.ptp(paths[n][shown[n]], axis=0).max() for n in runs) + 2 * geometry["D"]
    fig = Figure(figsize=(size[0] * len(runs), size[1]))
    axes = fig.subplots(2, len(runs), squeeze=False, gridspec_kw={"height_ratios": [3, 2]})
    updates = [_column(axes[0, j], axes[1, j], name, run, paths[name], shown[name], geometry,
                       span / 2) for j, (name, run) in enumerate(runs.items())]
    clock = fig.text(0.5, 0.01, "", ha="center", va="bottom", fontsize=8)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.set_layout_engine("none")  # laid out once: otherwise every frame is drawn twice

    def update(i: int):
        clock.set_text(f"t = {times[i]:.2f} s")
        return [a for u in updates for a in u(times[i])] + [clock]

    return fig, update, len(times)


def _column(side, top, name: str, run: Run, path: np.ndarray, shown: np.ndarray,
            geometry: dict[str, float], half: float):
    """Draw one run's two views; return the function that moves them to time t."""
    R, h, D, L_r, c_R = (geometry[n] for n in ("R", "h", "D", "L_r", "c_R"))
    color = COLORS.get(name, "tab:green")
    reach = max(h, L_r) + R
    x_wm = run.x[shown, XW]
    side.set_ylim(-0.1, R + reach + 0.1)
    side.set_aspect("equal")
    marks = np.arange(np.floor(x_wm.min() - reach), x_wm.max() + reach + 0.25, 0.25)
    ground = [*side.plot(np.repeat(marks, 3), np.tile([0.0, -0.06, np.nan], len(marks)),
                         color="0.6", lw=0.8),  # marks every 0.25 m: the view follows the wheel
              side.axhline(0.0, color="0.4", lw=1)]
    side.set_title(name + (f" (fell at {run.fell_at:.2f} s)" if run.fell_at else ""),
                   fontsize=9)
    side.set_xlabel("side view", fontsize=8)
    wheel = side.add_patch(Circle((0.0, R), R, fill=False, color="k", lw=1.5))
    spoke, = side.plot([], [], color="k", lw=1)
    chassis, = side.plot([], [], color="0.3", lw=3, solid_capstyle="round")
    rider, = side.plot([], [], color=color, lw=5, solid_capstyle="round", alpha=0.8)
    cog, = side.plot([], [], "o", color="k", ms=3)
    mid = (path[shown].min(axis=0) + path[shown].max(axis=0)) / 2
    top.set_xlim(mid[0] - half, mid[0] + half)
    top.set_ylim(mid[1] - half, mid[1] + half)
    top.set_aspect("equal")
    top.set_xlabel("top view (yaw delta)", fontsize=8)
    trail, = top.plot([], [], color=color, lw=0.8, alpha=0.6)
    axle, = top.plot([], [], color="0.3", lw=2)
    wheels, = top.plot([], [], color="k", lw=4)
    for ax in (side, top):  # no ticks: tick labels would be most of each frame's cost
        ax.set_xticks([])
        ax.set_yticks([])
    Ts = run.t[1] - run.t[0] if len(run.t) > 1 else 1.0

    def move(t: float):
        k = min(int(round(t / Ts)), len(run.t) - 1)
        theta, x, yaw = run.x[k, TH], run.x[k, XW], run.x[k, DE]
        side.set_xlim(x - 1.2 * reach, x + 1.2 * reach)
        up, axle_pt = np.array([np.sin(theta), np.cos(theta)]), np.array([x, R])
        wheel.center = (x, R)
        turn = x / R  # rolling without slip
        spoke.set_data([x, x + R * np.sin(turn)], [R, R + R * np.cos(turn)])
        chassis.set_data(*np.c_[axle_pt, axle_pt + h * up])
        rider.set_data(*np.c_[axle_pt, axle_pt + L_r * up])
        cog.set_data(*(axle_pt + c_R * L_r * up)[:, None])
        heading = np.array([np.cos(yaw), np.sin(yaw)])
        across = np.array([-heading[1], heading[0]])
        ends = [path[k] + across * D / 2, path[k] - across * D / 2]
        axle.set_data(*np.c_[ends[0], ends[1]])
        tyres = [[e - heading * R, e + heading * R, [np.nan, np.nan]] for e in ends]
        wheels.set_data(*np.vstack([pt for tyre in tyres for pt in tyre]).T)
        trail.set_data(*path[:k + 1].T)
        return [*ground, wheel, spoke, chassis, rider, cog, trail, axle, wheels]

    return move


def save_gif(anim: FuncAnimation, path: Path, fps: float = 10.0, dpi: int = 60) -> None:
    """The animation as an (atomically written) GIF, via matplotlib's Pillow writer."""
    atomic.write_with(path, lambda tmp: anim.save(tmp, writer=PillowWriter(fps=fps), dpi=dpi))


def write_gif(fig: Figure, update: Callable[[int], list], n_frames: int, path: Path,
              fps: float, dpi: int = 60) -> None:
    """Frames 0 .. n_frames - 1 of ``update`` on ``fig`` as an (atomically written) GIF:
    what :func:`save_gif` writes, about twice as fast.

    Parameters
    ----------
    fig : Figure
        The animated figure (laid out once).
    update : callable
        ``update(i)`` moves the figure's artists to frame ``i`` and returns every artist
        that may change (FuncAnimation's convention for blitting).
    n_frames : int
        How many frames.
    path : Path
        The GIF to write.
    fps : float
        Frames per second (each frame lasts int(1000 / fps) ms, as matplotlib's writer).
    dpi : int
        Pixels per inch of the frames.

    The figure is drawn once without the moving artists (axes, titles, labels: text is
    most of a frame's cost); each frame restores that background and draws the moving
    artists over it in the order a full draw would (by z-order, then the axes' frames
    again), on one Agg canvas (no savefig per frame), and is mapped, without
    dithering, onto one palette that Pillow's fast octree computes from the first, middle
    and last frames together (instead of a palette computed for every frame). The frames'
    colours are a few dozen (white, greys, two line colours and their antialiased edges),
    so the shared palette loses nothing a viewer sees (``tests/test_figures.py`` compares
    both GIFs pixel by pixel).
    """
    from PIL import Image

    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    spines = [sp for ax in fig.axes for sp in ax.spines.values()]  # drawn over the moving
    moving = update(0)
    for artist in (*moving, *spines):
        artist.set_animated(True)
    canvas.draw()  # the background: everything that does not move
    background, frames = canvas.copy_from_bbox(fig.bbox), []
    size = canvas.get_width_height()
    for i in range(n_frames):
        moving = update(i)
        canvas.restore_region(background)
        for ax in fig.axes:
            for artist in sorted((a for a in moving if a.axes is ax), key=lambda a: a.zorder):
                ax.draw_artist(artist)
            for spine in ax.spines.values():  # as a full draw: the frames on top
                ax.draw_artist(spine)
        for artist in (a for a in moving if a.axes is None):  # figure text (the clock)
            fig.draw_artist(artist)
        frames.append(Image.frombuffer("RGBA", size, canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
                      .convert("RGB"))  # a copy, without alpha (in C: 5x NumPy's copy)
    for artist in (*moving, *spines):
        artist.set_animated(False)
    sample = np.concatenate([np.asarray(frames[k])
                             for k in sorted({0, n_frames // 2, n_frames - 1})])
    palette = Image.fromarray(sample).quantize(256, method=Image.Quantize.FASTOCTREE)
    images = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    atomic.write_with(path, lambda tmp: images[0].save(
        tmp, format="GIF", save_all=True, append_images=images[1:],
        duration=int(1000 / fps), loop=0))


def save_case_gif(runs: dict[str, Run], sc: Scenario, path: Path) -> None:
    """A case's runs side by side, cheap to render (:data:`CASE_GIF_FPS`, small): until one
    second after the first fall, at most :data:`CASE_GIF_SECONDS`."""
    falls = [r.fell_at for r in runs.values() if r.fell_at is not None]
    t_max = min([CASE_GIF_SECONDS, *(f + 1.0 for f in falls)])
    fig, update, n_frames = _scene(runs, sc.plant_params(), CASE_GIF_FPS, t_max, SIZE)
    write_gif(fig, update, n_frames, path, CASE_GIF_FPS)
