"""``codegen/replay_functions.py`` on its own: the forward sensitivities of the EKF's steps
built here in the test process from the made-up plant of ``test_codegen_functions`` and the
made-up set of ``test_sensor_functions`` (and the full state), against the steps they
differentiate: the nominal outputs equal the step's, the whitened innovation equals NumPy's
L^-1 nu, and every tangent equals central differences of the step along the same direction.

Independent of the committed ``generated/`` code (the generated pass is checked against
central differences of the compiled replay in ``test_replay_jacobian.py``)."""

import casadi as ca
import numpy as np
import pytest

from sbr_codegen.codegen import functions as F
from sbr_codegen.codegen import replay_functions as RF
from sbr_codegen.codegen import sensor_functions as SF
from sbr_codegen.derivation import sensors
from tests.test_codegen_functions import _toy_x_dot
from tests.test_sensor_functions import TOY, _point

NX, NXA = F.NX, F.NXA
#: The relative step of the central differences (and twice it, for their own error).
STEP = 1e-6


@pytest.fixture(scope="module")
def fns() -> dict[str, ca.Function]:
    plant = F.Plant.from_sympy(_toy_x_dot())
    built = {f.name(): f for f in [*F.ekf_functions("toy", plant),
                                   *SF.sensor_functions("toy", plant, "toy", TOY)]}
    sets = {"full_state": sensors.sets()["full_state"], "toy": TOY}
    replay = RF.replay_functions("toy", built, sets)
    assert [f.name().removeprefix("toy_") for f in replay] == list(RF.set_signatures(sets))
    return {f.name().removeprefix("toy_"): f for f in [*built.values(), *replay]}


def _args(fn: ca.Function, seed: int) -> dict[str, np.ndarray]:
    """A point of ``fn``'s arguments: the made-up set's (x, rider, bias, P, u, p) cut to its
    sizes, readings, variances, one channel lost, a Q, a dt, and a random direction for
    every tangent."""
    xa, P, u, p, rng = _point(seed)
    out = {"xa": xa, "xa_pred": xa, "P": P, "P_pred": P, "u": u, "p": p, "dt": 1e-3,
           "Q": 1e-6 * np.eye(len(xa))}
    for name in fn.name_in():
        rows = fn.size1_in(fn.index_in(name))
        if name in ("xa", "xa_pred", "P", "P_pred", "Q"):
            out[name] = out[name][:rows, :rows] if out[name].ndim == 2 else out[name][:rows]
        if name == "z":
            out[name] = rng.uniform(-1, 1, rows)
        if name == "r_meas":
            out[name] = rng.uniform(0.1, 2.0, rows)
        if name == "valid":  # one channel lost
            out[name] = (np.arange(rows) != seed % rows).astype(float)
        if name in ("dxa", "dp", "dz"):
            out[name] = rng.uniform(-1, 1, rows)
        if name == "dP":
            a = rng.uniform(-1, 1, (rows, rows))
            out[name] = 1e-3 * (a + a.T)  # a covariance's tangent is symmetric
    return out


def _base(fns, short: str) -> tuple[ca.Function, list[str]]:
    """The step a replay function differentiates and the names of its tangent seeds."""
    step = short.replace("replay_", "", 1)
    if step == "update_full_state":
        return fns["ekf_update_diagonal"], ["xa_pred", "P_pred", "z"]
    if step.startswith("measure_"):
        return fns[step], ["xa"]
    return fns[f"ekf_{step}"], ["xa_pred", "P_pred", "z"] if "update" in step else ["xa", "P"]


def _whiten(S: np.ndarray, nu: np.ndarray, valid: np.ndarray) -> np.ndarray:
    used = valid > 0
    L = np.linalg.cholesky(S[np.ix_(used, used)])
    e = np.zeros(len(nu))
    e[used] = np.linalg.solve(L, nu[used])
    return e


def _outputs(fns, short: str, a: dict) -> list[np.ndarray]:
    """The step's outputs at ``a`` (and for an update, the whitened innovation)."""
    base, _ = _base(fns, short)
    given = {k: a["z" if k == "y" else k] for k in base.name_in()}  # the full state's y
    outs = [base.call(given)[n].full() for n in base.name_out()]
    if "update" not in short:
        return outs
    if short.endswith("full_state"):
        S = a["P_pred"][:NX, :NX] + np.diag(a["r_meas"])
    else:
        cov = fns["innovation_covariance_toy"]
        n_h = cov.size1_in(0)
        xa = np.r_[a["xa_pred"], np.zeros(n_h - len(a["xa_pred"]))]
        P = np.zeros((n_h, n_h))
        P[:len(a["xa_pred"]), :len(a["xa_pred"])] = a["P_pred"]
        S = cov(xa, P, a["r_meas"], a["u"], a["p"]).full()
    return [outs[0], outs[1], _whiten(S, np.ravel(outs[2]), a["valid"])]


@pytest.mark.parametrize("seed", range(2))
def test_each_tangent_is_the_steps_central_difference(fns, seed):
    for short in RF.set_signatures({"full_state": sensors.sets()["full_state"], "toy": TOY}):
        fn = fns[short]
        a = _args(fn, seed)
        got = fn.call({k: a[k] for k in fn.name_in()})
        nominal = _outputs(fns, short, a)
        n_out = len(nominal)
        for k, value in enumerate(nominal):  # the nominal outputs are the step's
            np.testing.assert_allclose(got[fn.name_out(k)].full().ravel(), np.ravel(value),
                                       rtol=1e-12, atol=1e-12, err_msg=(short, k))

        def central(h: float, a: dict = a, short: str = short) -> list[np.ndarray]:
            seeds = {"xa": "dxa", "xa_pred": "dxa", "P": "dP", "P_pred": "dP", "z": "dz"}
            hi, lo = dict(a), dict(a)
            for name in (*_base(fns, short)[1], "p"):
                d = a[seeds.get(name, "dp")]
                hi[name], lo[name] = a[name] + h * d, a[name] - h * d
            return [(np.ravel(x) - np.ravel(y)) / (2 * h) for x, y in
                    zip(_outputs(fns, short, hi), _outputs(fns, short, lo), strict=True)]

        cd, cd2 = central(STEP), central(2 * STEP)
        for k in range(n_out):
            tangent = got[fn.name_out(n_out + k)].full().ravel()
            # within 3 times the central difference's own error (|cd - cd2|: its truncation
            # and rounding; tests/test_replay_jacobian.py), plus the rounding of the step's
            # outputs over the step (1e-15 of them, over 2e-6) where cd happens to equal cd2
            bound = 3 * np.abs(cd[k] - cd2[k]) + 1e-9 * (1 + np.abs(nominal[k]).max())
            assert np.all(np.abs(tangent - cd[k]) <= bound), (short, k)


#: The module docstring's signatures: (arguments, outputs) of each kind of replay function.
DOCUMENTED = {
    "replay_predict": (["xa", "P", "u", "p", "Q", "dt", "dxa", "dP", "dp"],
                       ["xa_pred", "P_pred", "dxa_pred", "dP_pred"]),
    "replay_update": (["xa_pred", "P_pred", "z", "r_meas", "valid", "u", "p", "dxa", "dP", "dp",
                       "dz"], ["xa", "P", "e", "dxa_new", "dP_new", "de"]),
    "replay_measure": (["xa", "u", "p", "dxa", "dp"], ["z", "dz"]),
}


def test_every_replay_function_has_the_documented_names_and_its_signatures_shapes(fns):
    """The names of the module docstring; the shapes the signatures give (what the
    manifest and header tell the runtime) are the built function's, each tangent of its
    nominal's shape."""
    replay = {k: f for k, f in fns.items() if k.startswith("replay_")}
    sigs = RF.set_signatures({"full_state": sensors.sets()["full_state"], "toy": TOY})
    assert len(replay) == 6 == len(sigs)  # predict, two updates, TOY's measure, bias pair
    for key, f in replay.items():
        kind = "_".join(key.split("_")[:2])
        assert (f.name_in(), f.name_out()) == DOCUMENTED[kind], key
        args, outs = sigs[key]
        assert [(f.size1_in(k), f.size2_in(k)) for k in range(f.n_in())] == [
            (r, c) for _, r, c in args], key
        assert [(f.size1_out(k), f.size2_out(k)) for k in range(f.n_out())] == [
            (r, c) for _, r, c in outs], key
        half = f.n_out() // 2
        assert [f.size_out(k) for k in range(half)] == [
            f.size_out(k) for k in range(half, f.n_out())], key


def test_the_manifest_entries_drop_the_set_name_once_and_leave_the_shared_predict_out():
    """emit.sensor_entry files each set's replay functions under these keys;
    ``replay_predict`` (the full state's, shared by every set without bias states) is
    among no set's entries."""
    full = sensors.sets()["full_state"]
    assert RF.entries("toy", "full_state", full) == {
        "replay_update": "toy_replay_update_full_state"}
    want = {"replay_update": "toy_replay_update_toy", "replay_measure": "toy_replay_measure_toy",
            "replay_update_bias": "toy_replay_update_toy_bias",
            "replay_predict_bias": "toy_replay_predict_toy_bias"}
    assert RF.entries("toy", "toy", TOY) == want
    # a set named like a key's own word still gets four distinct keys, the same ones
    assert set(RF.entries("toy", "bias", TOY)) == set(want)
