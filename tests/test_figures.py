"""The figures drawn fast look as drawn in full: lines from their extrema per bin
(plots.decimate) against every sample, pixel by pixel; the case GIF by blitting with one
palette (animation.write_gif) against matplotlib's Pillow writer, frame by frame."""

import dataclasses

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from sbr_codegen.report import animation, plots
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case

Image = pytest.importorskip("PIL.Image")

#: Antialiasing only: where the kept polyline crosses a pixel column differently inside
#: it, a pixel's ink coverage changes, never by a whole line's contrast. A line missing or
#: drawn elsewhere changes its pixels by its full contrast (a blue or red line on white:
#: 150-255 in some channel), so: no pixel by more than a quarter of the range, and at most
#: 0.5 % of the pixels by more than 8 of 255 (measured: at most 47 and 0.12 %).
MAX_CHANNEL, VISIBLE, MAX_VISIBLE_SHARE = 64, 8, 0.005


def _pixels(fig, dpi: int = 110) -> np.ndarray:
    """The figure as saved (files.save_figure's dpi): RGB, as ints."""
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].astype(int)


def _differ(a: np.ndarray, b: np.ndarray) -> tuple[int, float]:
    d = np.abs(a - b).max(axis=2)
    return int(d.max()), float((d > VISIBLE).mean())


@pytest.fixture(scope="module")
def case2():
    """Case 2 over 60 s: SMC falls at 13.4 s (a line that ends early, then blows up)."""
    sc = load_case(2)
    return {c: sim.simulate(sc, c) for c in ("ESMC", "SMC")}


def test_decimate_keeps_every_extremum_in_order():
    rng = np.random.default_rng(0)
    x = np.arange(100_003) * 1e-3
    y = np.cumsum(rng.standard_normal(x.size))
    y[54_321] = 1e3  # a one-sample spike
    xd, yd = plots.decimate(x, y, bins=500)
    assert len(xd) <= 4 * 500 and np.all(np.diff(xd) > 0)
    assert xd[0] == x[0] and xd[-1] == x[-1] and yd.max() == 1e3 and yd.min() == y.min()
    k = -(-x.size // 500)
    for b in range(0, 500, 37):  # each bin's extremes are kept
        part = slice(b * k, min((b + 1) * k, x.size))
        inside = (xd >= x[part][0]) & (xd <= x[part][-1])
        assert yd[inside].max() == y[part].max() and yd[inside].min() == y[part].min()
    assert np.array_equal(plots.decimate(x[:2000], y[:2000], bins=500)[1], y[:2000])  # short


def test_case_figure_decimated_looks_as_drawn_in_full(case2):
    full = _pixels(plots.case_figure(case2, "Case 2", bins=None))
    fast = _pixels(plots.case_figure(case2, "Case 2"))
    worst, visible = _differ(full, fast)
    assert worst <= MAX_CHANNEL and visible <= MAX_VISIBLE_SHARE, (worst, visible)


def test_naive_subsampling_would_fail_the_comparison(case2):
    """The comparison can fail: every 30th sample (as many points as the bins keep) loses
    the chattering's extremes and the fall's last samples."""
    thin = {c: dataclasses.replace(r, t=r.t[::30], x=r.x[::30],
                                   u=r.u[::30][:len(r.t[::30]) - 1],
                                   ref=r.ref[::30][:len(r.t[::30]) - 1])
            for c, r in case2.items()}
    full = _pixels(plots.case_figure(case2, "Case 2", bins=None))
    worst, visible = _differ(full, _pixels(plots.case_figure(thin, "Case 2", bins=None)))
    assert worst > MAX_CHANNEL or visible > MAX_VISIBLE_SHARE


def test_ekf_figure_decimated_looks_as_drawn_in_full():
    sc = load_case(1).with_changes(duration=20.0)
    run = sim.simulate(sc, "ESMC")
    truth = (sc.rider.M_R, sc.rider.L_r)
    full = _pixels(plots.ekf_figure(run, truth, "EKF", t_max=20.0, bins=None))
    fast = _pixels(plots.ekf_figure(run, truth, "EKF", t_max=20.0))
    worst, visible = _differ(full, fast)
    assert worst <= MAX_CHANNEL and visible <= MAX_VISIBLE_SHARE, (worst, visible)


#: One palette for all frames instead of one per frame: a pixel's colour moves to the
#: nearest of 256 entries chosen from other frames, by a few levels where antialiased
#: edges blend colours (measured: 0.013 % of the pixels by more than 16, none by more than
#: 78). A moving artist drawn in the wrong order, twice, or not at all changes whole edges
#: by its contrast: more than 0.1 % of a frame.
GIF_VISIBLE, GIF_MAX_SHARE, GIF_MAX_CHANNEL = 16, 0.001, 128


def test_case_gif_blitted_looks_as_matplotlib_writes_it(tmp_path):
    sc = load_case(1).with_changes(duration=8.0)
    runs = {c: sim.simulate(sc, c) for c in ("ESMC", "SMC")}
    fps, t_max = animation.CASE_GIF_FPS, runs["SMC"].fell_at + 1.0
    animation.save_gif(animation.animate(runs, p=sc.plant_params(), fps=fps, t_max=t_max),
                       tmp_path / "reference.gif", fps)
    animation.save_case_gif(runs, sc, tmp_path / "fast.gif")
    with Image.open(tmp_path / "reference.gif") as ref, Image.open(tmp_path / "fast.gif") as new:
        assert (new.n_frames, new.size, new.info["duration"]) == \
            (ref.n_frames, ref.size, ref.info["duration"]) and new.n_frames > 60
        for i in range(ref.n_frames):
            ref.seek(i)
            new.seek(i)
            a = np.asarray(ref.convert("RGB")).astype(int)
            b = np.asarray(new.convert("RGB")).astype(int)
            d = np.abs(a - b).max(axis=2)
            assert d.max() <= GIF_MAX_CHANNEL and (d > GIF_VISIBLE).mean() <= GIF_MAX_SHARE, i


def test_case_figure_redrawn_for_another_case_equals_a_new_one(case2):
    """The figure a worker reuses (plots.CaseFigure) draws the second case exactly as a
    new figure does: no line, legend, limit or colour of the first case is left."""
    sc = load_case(1).with_changes(duration=7.5)
    other = {c: sim.simulate(sc, c) for c in ("SMC", "ESMC")}  # other order, other span
    reused = plots.CaseFigure()
    reused.draw(other, "Case 1")
    again = _pixels(reused.draw(case2, "Case 2"))
    assert np.array_equal(again, _pixels(plots.case_figure(case2, "Case 2")))


def test_case_gif_from_the_first_seconds_again_equals_the_gif_of_the_whole_runs(tmp_path):
    """`reproduce` draws case1.gif in its own process from case 1's first seconds run again
    (report.reproduce_files.write_animation): the same file as from the case's whole runs."""
    from sbr_codegen.report.reproduce_files import write_animation
    from sbr_codegen.studies.reproduce.cases import run_scenario
    from sbr_codegen.timing import PartTimes

    sc = load_case(1).with_changes(controllers=["ESMC", "SMC"])  # 60 s: SMC falls at 6.9 s
    runs, res = run_scenario(sc)
    animation.save_case_gif(runs, sc, tmp_path / "whole.gif")
    write_animation(sc, res, PartTimes(), out=tmp_path)
    assert (tmp_path / "case1.gif").read_bytes() == (tmp_path / "whole.gif").read_bytes()
    late = dataclasses.replace(runs["ESMC"], fell_at=30.0)  # a fall after the GIF's span
    res.metrics["ESMC"]["fell_at"] = 30.0                   # still names it in the title
    animation.save_case_gif({"ESMC": late, "SMC": runs["SMC"]}, sc, tmp_path / "whole.gif")
    write_animation(sc, res, PartTimes(), out=tmp_path)
    assert (tmp_path / "case1.gif").read_bytes() == (tmp_path / "whole.gif").read_bytes()


def _searched(fig):
    """``fig`` with matplotlib's own placement searches back on (private flags: what
    ``set_title(y=...)`` and ``set_label_coords`` turn off), for the comparison below."""
    for ax in fig.axes:
        ax._autotitlepos = None  # as a new Axes: search where the title goes
        ax.xaxis._autolabelpos = True
    return fig


def test_fixed_title_and_label_places_are_where_matplotlib_puts_them(case2):
    """The figures place their axes titles (Fig 28, Fig 29) and the case figure its empty x
    labels without matplotlib's search for a free place: the very pixels of the search."""
    from sbr_codegen.studies.reproduce import reproduction

    geometry = reproduction.rider_geometry()
    mr, lr = np.array([0.0, 100.0, 200.0]), np.array([1.0, 2.0])
    maps = {"SMC_fell": np.array([[0, 0], [0, 1], [1, 1]], bool),
            "SMC_ran": np.array([[1, 1], [0, 1], [1, 1]], bool)}
    for build in (lambda: plots.rider_figure(geometry),
                  lambda: plots.boundary_figure(mr, lr, maps),
                  lambda: plots.case_figure(case2, "Case 2")):
        assert np.array_equal(_pixels(build()), _pixels(_searched(build())))
