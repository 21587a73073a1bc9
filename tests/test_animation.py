"""The robot animation (sbr_codegen.report.animation) and the notebook conveniences of
Run (repr, to_dataframe)."""

import sys
from dataclasses import replace

import numpy as np
import pytest

from sbr_codegen.report import animation
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case


@pytest.fixture(scope="module")
def one_second():
    sc = load_case(1).with_changes(duration=1.0)
    return sc, {c: sim.simulate(sc, c) for c in ("ESMC", "SMC")}


def test_one_second_run_renders_to_a_gif_with_the_expected_frames(one_second, tmp_path):
    Image = pytest.importorskip("PIL.Image")
    sc, runs = one_second
    fps, dpi = 10.0, 40
    anim = animation.animate(runs, p=sc.plant_params(), fps=fps, size=(2.0, 3.0))
    gif = tmp_path / "runs.gif"
    animation.save_gif(anim, gif, fps=fps, dpi=dpi)
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == 11  # t = 0, 0.1, ..., 1.0 s
        assert im.size == (2 * 2 * dpi, 3 * dpi)
        assert im.info["duration"] == 100  # ms per frame
    assert not list(tmp_path.glob(".*"))  # written atomically


def test_frames_run_to_the_longest_run_or_t_max(tmp_path):
    Image = pytest.importorskip("PIL.Image")
    sc = load_case(1).with_changes(duration=8.0)
    runs = {c: sim.simulate(sc, c) for c in ("ESMC", "SMC")}
    assert runs["SMC"].fell_at is not None and runs["ESMC"].fell_at is None
    times = animation.frame_times(runs, fps=8.0)
    assert times[-1] == pytest.approx(8.0) and len(times) == 65
    assert len(animation.frame_times(runs, 8.0, t_max=2.0)) == 17
    assert animation.frame_times({"SMC": runs["SMC"]}, 8.0)[-1] <= runs["SMC"].fell_at
    one = animation.animate(runs["SMC"], fps=8.0, t_max=0.5, size=(1.5, 2.0))  # a run alone
    animation.save_gif(one, tmp_path / "smc.gif", fps=8.0, dpi=30)
    with Image.open(tmp_path / "smc.gif") as im:
        assert im.n_frames == 5


def test_planar_path_integrates_the_wheel_travel_along_the_heading(one_second):
    _, runs = one_second
    run = runs["ESMC"]
    straight = replace(run, x=run.x * [1, 1, 1, 1, 0, 0])  # delta = 0: X is x_wm, Y is 0
    path = animation.planar_path(straight)
    travel = run.x[:, 2] - run.x[0, 2]
    assert np.abs(path[:, 0] - travel).max() <= 1e-6 * np.abs(travel).max()
    assert not path[:, 1].any()
    turned = animation.planar_path(replace(straight, x=straight.x + [0, 0, 0, 0, np.pi / 2, 0]))
    assert np.array_equal(turned[:, 1], path[:, 0])  # heading +y: the same travel along Y
    assert np.abs(turned[:, 0]).max() <= 1e-15 * np.abs(path[:, 0]).max()


def test_run_repr_is_one_short_line(one_second):
    _, runs = one_second
    text = repr(runs["ESMC"])
    assert text.startswith("Run(ESMC, 1001 samples over 1.000 s, upright") and "\n" not in text
    fell = sim.simulate(load_case(1).with_changes(duration=8.0), "SMC")
    assert f"fell at {fell.fell_at:.3f} s" in repr(fell)


def test_to_dataframe_needs_pandas_only_when_called(one_second, monkeypatch):
    _, runs = one_second
    monkeypatch.setitem(sys.modules, "pandas", None)  # as if pandas were not installed
    with pytest.raises(ImportError, match="Run.to_dataframe needs pandas"):
        runs["ESMC"].to_dataframe()


def test_to_dataframe(one_second):
    pytest.importorskip("pandas")
    _, runs = one_second
    run = runs["SMC"]
    df = run.to_dataframe()
    assert df.shape == (len(run.t), 6 + 2 + 2 + 6 + 2) and df.index.name == "t"
    assert np.array_equal(df["theta_p"].to_numpy(), run.x[:, 0])
    assert np.array_equal(df["v_theta"].to_numpy()[:-1], run.u[:, 0])
    assert np.isnan(df["v_theta"].iloc[-1]) and np.array_equal(df["L_r_hat"], run.estimate[:, 1])
