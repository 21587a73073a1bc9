"""Batches and sweeps of the compiled rollout (single runs: test_closed_loops.py)."""

import json

import numpy as np
import pytest

from sbr_codegen.cli import main
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.reproduce import sweep


def test_batch_results_independent_of_batch_size_and_threads():
    sc = load_case(1).with_changes(duration=1.0)
    shared = sim.run_signals(sc)
    rng = np.random.default_rng(1)
    preps = [sim.prepare(sc, "ESMC", p_plant=g.params(M_R=m, L_r=l),
                          signals=shared)
             for m, l in zip(rng.uniform(0, 250, 12), rng.uniform(0, 3, 12), strict=True)]
    one = sim.simulate_batch(preps, 1)
    two = sim.simulate_batch(preps, 2)
    split = sim.simulate_batch(preps[:5], 2) + sim.simulate_batch(preps[5:], 1)
    assert one == two == split
    # and each equals the full single rollout
    i_mr, i_lr = g.ESTIMATED_INDEX
    full = sim.simulate(sc.with_changes(M_R=preps[3].plant.p[i_mr],
                                        L_r=preps[3].plant.p[i_lr]), "ESMC")
    assert one[3]["M_R_hat"] == full.estimate[-1, 0]


def test_sweep_cli_3x3(tmp_path):
    out = tmp_path / "sw"
    assert main(["sweep", "--mr", "0:200:3", "--lr", "0:3:3", "--k-theta", "2",
                 "--duration", "8", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["grid"] == {"M_R": [0.0, 100.0, 200.0], "L_r": [0.0, 1.5, 3.0]}
    assert np.array(s["SMC"]["fell"]).shape == (3, 3)
    assert s["SMC"]["fell"][2][2] is True  # 200 kg, 3 m with K_theta = 2: case 1, falls ~6.9 s
    assert s["ESMC"]["fell"][2][2] is False
    for name in ("sweep.npz", "sweep.csv", "sweep.png"):
        assert (out / name).stat().st_size > 0


@pytest.mark.parametrize("arg", ["--mr=5:1:3", "--lr=0:3", "--mr=-1:3:3", "--lr=a:b:c",
                                 "--k-theta=-2", "--threads=0"])
def test_sweep_bad_ranges_exit_2(arg, capsys, tmp_path):
    assert main(["sweep", arg, "--out", str(tmp_path / "x")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_dask_local_cluster_equals_local_path():
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    sc = load_case(1).with_changes(duration=1.0)
    mr, lr = np.array([0.0, 150.0]), np.array([1.0, 3.0])
    k = {"ESMC": 2.0, "SMC": 2.0}
    local = sweep.sweep(sc, mr, lr, k, threads=2)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        calls = []
        remote = sweep.sweep(sc, mr, lr, k, client=client,
                             progress=lambda done, total: calls.append((done, total)))
        batches = []  # 17 x 16 = 272 points: two tasks of at most 256, each when it is back
        sweep.sweep(sc.with_changes(duration=0.01), np.linspace(0.0, 250.0, 17),
                    np.linspace(0.5, 3.0, 16), k, client=client,
                    progress=lambda done, total: batches.append((done, total)))
    assert calls == [(4, 4)]  # one batch of the 2 x 2 grid, reported when it is back
    assert batches == [(256, 272), (272, 272)]
    assert local.keys() == remote.keys()
    for key in local:
        np.testing.assert_array_equal(local[key], remote[key])
