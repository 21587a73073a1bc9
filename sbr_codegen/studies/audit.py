"""The computations of `sbr-codegen audit`: the paper's model (Eqs 3-58,
:mod:`sbr_codegen.derivation.newton`) against the independent Lagrangian model
(:mod:`sbr_codegen.derivation.lagrange`), evaluated through the generated C functions, in seven
sections (:data:`SECTIONS`, :func:`compute`); data only, nothing written.

Every number comes from the generated ``dynamics`` / ``dynamics_jacobians``, except
where a cause of a difference is removed from the paper's model: the pitch inertia
(by moving the paper's J_v so that Eq 36's ``J + M L^2`` becomes the Lagrangian's
``J_pitch``), the yaw inertia (by moving M in the yaw row only, which sees M only
through J_delta = M D^2/12, Eq 5), and the ``C_theta (1 + sin^2 theta_p)`` of Eqs 8-9
(rebuilt symbolically from the paper's Eqs 36 and 42 with ``C/(1 + sin^2)`` in the
pitch row, :mod:`sbr_codegen.derivation.variants`; the rebuilt model with the factor kept reproduces
the generated one).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np
import sympy as sp

from sbr_codegen.derivation import lagrange as La
from sbr_codegen.derivation import newton as Nw
from sbr_codegen.derivation import observability as Ob
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation import variants as V
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import limits, sim
from sbr_codegen.runtime.scenario import Scenario, case_numbers, load_case
from sbr_codegen.studies import identifiability as Id
from sbr_codegen.studies.claims import PAIR, paper_of
from sbr_codegen.studies.reproduce.cases import LOWER_CASE, UPPER_CASE

SECTIONS = ("linearization", "poles", "large_angle", "passivity", "closed_loop",
            "identifiability", "sensors")
MODELS = ("paper", "lagrangian")
ALL_MODELS = ("paper", "lagrangian", "lagrangian_relative")
I_MR, I_LR, I_JV, I_MV = (g.PARAM_NAMES.index(n) for n in ("M_R", "L_r", "J_v", "M_V"))
ZX, ZU, ZD = np.zeros(g.NX), np.zeros(g.NU), np.zeros(g.ND)
EQUAL_RTOL = 1e-12
PITCH_ANGLES = (0.2, 0.5, 1.0)  # rad
YAW_ANGLES = (0.2, 0.5, 1.0)  # rad
RATE = 0.5  # rad/s: the "moderate rate" of the pitch (or yaw) points
UNIT = np.array([1.0, 1.0])  # V: v_theta = v_delta = 1


def riders() -> dict[str, tuple[float, float]]:
    """Nominal rider (symbols.NOMINAL) and the paper's upper/lower limits (cases 1, 5)."""
    up, low = load_case(UPPER_CASE).rider, load_case(LOWER_CASE).rider
    return {"nominal": (float(g.NOMINAL[I_MR]), float(g.NOMINAL[I_LR])),
            "upper": (up.M_R, up.L_r), "lower": (low.M_R, low.L_r)}


def rider_params(M_R: float, L_r: float) -> np.ndarray:
    return g.params(M_R=M_R, L_r=L_r)


def linearize(model: str, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A = df/dx, B = df/du at the upright (x = 0, u = 0, d = 0), generated Jacobians."""
    A, B, _ = g.model(model).dynamics_jacobians(ZX, ZU, p, ZD)
    return A, B


def rel_diff(a: float, b: float) -> float:
    """|a - b| / max(|a|, |b|) (0 when both are 0)."""
    big = max(abs(a), abs(b))
    return 0.0 if big == 0 else abs(a - b) / big


def is_equal(a: float, b: float) -> bool:
    return abs(a - b) <= EQUAL_RTOL * max(abs(a), abs(b))


def linearization() -> dict:
    """linearization.<model>.<rider> = {"A": 6x6, "B": 6x2}."""
    out: dict = {m: {} for m in MODELS}
    for rider, (mr, lr) in riders().items():
        for m in MODELS:
            A, B = linearize(m, rider_params(mr, lr))
            out[m][rider] = {"A": A.tolist(), "B": B.tolist()}
    return out


# ---------------------------------------------------------------------------- inertias
_INERTIA_FN = {k: sp.lambdify([S.PARAMS], La.INERTIAS[k][0], "math")
               for k in ("J_pitch", "J_paper_eq36")}


def pitch_inertias(p: np.ndarray) -> tuple[float, float]:
    """(Lagrangian J_pitch about the axle, the paper's Eq 36 J_v + M_R L_r^2/3 + M L^2)."""
    return tuple(float(_INERTIA_FN[k](list(p))) for k in ("J_pitch", "J_paper_eq36"))


def with_lagrangian_pitch_inertia(p: np.ndarray) -> np.ndarray:
    """Parameters for the paper's model whose Eq 36 inertia equals the Lagrangian's:
    J_v enters the paper's model only through J = J_r + J_v (Eq 24)."""
    j_lag, j_paper = pitch_inertias(p)
    q = p.copy()
    q[I_JV] += j_lag - j_paper
    return q


def with_yaw_mass(p: np.ndarray, factor: float) -> np.ndarray:
    """Parameters with M = M_R + M_V scaled by ``factor``: in the yaw row of both models M
    enters only through J_delta = M D^2/12 (Eq 5), so this scales J_delta there."""
    q = p.copy()
    q[I_MR] = factor * (p[I_MR] + p[I_MV]) - p[I_MV]
    return q


def upright_attribution() -> dict:
    """Per rider: both pitch inertias, d(theta_ddot)/d(theta) of each model, and the
    paper's linearisation recomputed with the Lagrangian's pitch inertia vs the Lagrangian."""
    out = {}
    for rider, (mr, lr) in riders().items():
        p = rider_params(mr, lr)
        (Ap, Bp), (Al, Bl) = linearize("paper", p), linearize("lagrangian", p)
        Aq, Bq = linearize("paper", with_lagrangian_pitch_inertia(p))
        j_lag, j_paper = pitch_inertias(p)
        out[rider] = {
            "J_pitch_lagrangian": j_lag, "J_pitch_paper_eq36": j_paper,
            "dtheta_ddot_dtheta": {"paper": Ap[1, 0], "lagrangian": Al[1, 0],
                                   "paper_with_lagrangian_inertia": Aq[1, 0]},
            "max_rel_diff_before": max(_max_rel(Ap, Al), _max_rel(Bp, Bl)),
            "max_rel_diff_after": max(_max_rel(Aq, Al), _max_rel(Bq, Bl)),
            "yaw_rows_equal": bool(all(is_equal(a, b) for a, b in zip(
                np.r_[Ap[4:].ravel(), Bp[4:].ravel()], np.r_[Al[4:].ravel(), Bl[4:].ravel()],
                strict=True)))}
    return out


def _max_rel(a: np.ndarray, b: np.ndarray) -> float:
    return max(rel_diff(x, y) for x, y in zip(a.ravel(), b.ravel(), strict=True))


# ---------------------------------------------------------------------------- poles
def eigen(A: np.ndarray) -> list[list[float]]:
    """Eigenvalues as [re, im], largest real part first."""
    ev = sorted(np.linalg.eigvals(A), key=lambda z: (-z.real, -z.imag))
    return [[float(z.real), float(z.imag)] for z in ev]


def poles() -> dict:
    """poles.<model>.<rider> = eigenvalues of A (list of [re, im])."""
    return {m: {rider: eigen(linearize(m, rider_params(mr, lr))[0])
                for rider, (mr, lr) in riders().items()} for m in MODELS}


def unstable_pole(model: str, M_R: float, L_r: float) -> float:
    return max(np.linalg.eigvals(linearize(model, rider_params(M_R, L_r))[0]).real)


def pole_sweep(n: int = 51) -> dict:
    """Unstable pole vs M_R (0-250 kg) at a few L_r, and vs L_r (0-3 m) at a few M_R."""
    m_r, l_r = np.linspace(0, 250, n), np.linspace(0, 3, n)
    return {"M_R": m_r, "L_r": l_r,
            "vs_M_R": {(m, lr): np.array([unstable_pole(m, x, lr) for x in m_r])
                       for m in MODELS for lr in (1.0, 1.8, 3.0)},
            "vs_L_r": {(m, mr): np.array([unstable_pole(m, mr, x) for x in l_r])
                       for m in MODELS for mr in (40.0, 80.0, 200.0)}}


# ---------------------------------------------------------------------------- large angle
@cache
def paper_variant(sin2_factor: bool = True, back_emf: str = "absolute") -> Callable:
    """(theta_p_ddot, x_wm_ddot)(x, u, p, d) of
    :func:`sbr_codegen.derivation.variants.pitch_travel`."""
    sol = V.pitch_travel(sin2_factor, back_emf)
    fn = sp.lambdify([S.STATE, S.INPUT, S.PARAMS, S.DISTURBANCE], list(sol), "math")
    return lambda x, u, p, dist=ZD: np.array(fn(list(x), list(u), list(p), list(dist)))


#: Attribution keys -> what each removes (the change of the paper's value when removed).
CAUSES = {"total": "total (lagrangian − paper)",
          "pitch_inertia": "pitch inertia: Eq 36's J + M L² → J_pitch",
          "sin2_factor": "C_θ (1 + sin² θ_P) → C_θ (F_Cθ, Eq 8)",
          "yaw_inertia": "yaw inertia: J_δ → J_δ cos² δ (Eqs 4, 57-58)",
          "residual": "residual",
          "back_emf_relative": "back-EMF relative − absolute (Eq 29)"}
PITCH_Q = ("theta_p_ddot(u=0)", "theta_p_ddot(u=1V)", "x_wm_ddot(u=0)", "x_wm_ddot(u=1V)",
           "dtheta_p_ddot/dv_theta", "dx_wm_ddot/dv_theta")
YAW_Q = ("delta_ddot(u=0)", "delta_ddot(u=1V)", "ddelta_ddot/dv_delta")


def _pitch_values(f: Callable, x: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """PITCH_Q of a (theta_ddot, x_ddot) function (linear in u, so the gain is exact)."""
    a0, a1 = f(x, ZU, p), f(x, UNIT, p)
    return dict(zip(PITCH_Q, map(float, (a0[0], a1[0], a0[1], a1[1], *(a1 - a0))), strict=True))


def _generated_pitch(model: str) -> Callable:
    return lambda x, u, p: g.model(model).dynamics(x, u, p, ZD)[[1, 3]]


def pitch_point(theta: float, p: np.ndarray) -> dict:
    """Accelerations and gains at theta_p = theta, theta_p_dot = RATE; causes removed one by
    one from the paper's model; the attribution sums exactly to lagrangian - paper."""
    x = np.array([theta, RATE, 0, 0, 0, 0.0])
    q = with_lagrangian_pitch_inertia(p)
    variants = {
        "paper": _pitch_values(_generated_pitch("paper"), x, p),
        "lagrangian": _pitch_values(_generated_pitch("lagrangian"), x, p),
        "lagrangian_relative": _pitch_values(_generated_pitch("lagrangian_relative"), x, p),
        "paper_rebuilt": _pitch_values(paper_variant(), x, p),
        "paper_lagrangian_inertia": _pitch_values(_generated_pitch("paper"), x, q),
        "paper_lagrangian_inertia_no_sin2": _pitch_values(paper_variant(False), x, q),
        "paper_all_three_removed": _pitch_values(paper_variant(False, "relative"), x, q),
    }
    v = {k: np.array(list(d.values())) for k, d in variants.items()}
    parts = {"total": v["lagrangian"] - v["paper"],
             "pitch_inertia": v["paper_lagrangian_inertia"] - v["paper"],
             "sin2_factor": v["paper_lagrangian_inertia_no_sin2"] - v["paper_lagrangian_inertia"],
             "residual": v["lagrangian"] - v["paper_lagrangian_inertia_no_sin2"],
             "back_emf_relative": v["lagrangian_relative"] - v["lagrangian"]}
    return {"theta_p": theta, "x": x.tolist(), "values": variants,
            "attribution": {k: dict(zip(PITCH_Q, map(float, a), strict=True))
                            for k, a in parts.items()},
            "rebuild_error": float(np.abs(v["paper_rebuilt"] - v["paper"]).max()),
            "residual_vs_relative": float(np.abs(v["paper_all_three_removed"]
                                                 - v["lagrangian_relative"]).max())}


def _yaw_values(model: str, x: np.ndarray, p: np.ndarray) -> dict[str, float]:
    f = g.model(model).dynamics
    a0, a1 = f(x, ZU, p, ZD)[5], f(x, UNIT, p, ZD)[5]
    return dict(zip(YAW_Q, (float(a0), float(a1), float(a1 - a0)), strict=True))


def yaw_point(delta: float, p: np.ndarray) -> dict:
    """delta_ddot and its gain at delta, delta_dot = RATE; the paper's row with J_delta ->
    J_delta cos^2(delta) (the body term of the virtual-work yaw equation)."""
    x = np.array([0, 0, 0, 0, delta, RATE])
    variants = {m: _yaw_values(m, x, p) for m in ALL_MODELS}
    variants["paper_J_delta_cos2"] = _yaw_values("paper", x, with_yaw_mass(p, np.cos(delta)**2))
    v = {k: np.array(list(d.values())) for k, d in variants.items()}
    parts = {"total": v["lagrangian"] - v["paper"],
             "yaw_inertia": v["paper_J_delta_cos2"] - v["paper"],
             "residual": v["lagrangian"] - v["paper_J_delta_cos2"],
             "back_emf_relative": v["lagrangian_relative"] - v["lagrangian"]}
    return {"delta": delta, "x": x.tolist(), "values": variants,
            "attribution": {k: dict(zip(YAW_Q, map(float, a), strict=True))
                            for k, a in parts.items()}}


def large_angle() -> dict:
    p = g.params()
    return {"rider": "nominal", "rate": RATE, "unit_voltage": UNIT.tolist(),
            "upright": upright_attribution(),
            "pitch": [pitch_point(th, p) for th in PITCH_ANGLES],
            "yaw": [yaw_point(de, p) for de in YAW_ANGLES]}


# ---------------------------------------------------------------------------- passivity
@cache
def _energy_gradient(model: str) -> Callable:
    E = V.paper_energy(model == "paper_naive_yaw") if model.startswith("paper") \
        else La.mechanical_energy()
    fn = sp.lambdify([S.STATE, S.PARAMS], [sp.diff(E, x) for x in S.STATE], "numpy")
    return lambda X, P: np.array([np.broadcast_to(c, X.shape[0]) for c in fn(X.T, P.T)]).T


def sample_states(n: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Seeded states (|theta_p|, |delta| < 1.2, rates and x_wm in +-5) and riders
    (M_R 0-250 kg, L_r 0-3 m); other parameters nominal."""
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-1.2, 1.2, n), rng.uniform(-5, 5, n),
                         rng.uniform(-5, 5, n), rng.uniform(-5, 5, n),
                         rng.uniform(-1.2, 1.2, n), rng.uniform(-5, 5, n)])
    P = np.tile(g.NOMINAL, (n, 1))
    P[:, I_MR], P[:, I_LR] = rng.uniform(0, 250, n), rng.uniform(0, 3, n)
    return X, P


def power_terms(model: str, X: np.ndarray, P: np.ndarray, energy: str | None = None
                ) -> np.ndarray:
    """(n, 6) terms dE/dx_i * x_dot_i with u = d = 0, x_dot from the generated dynamics
    of ``model``, E that of ``energy`` (default: the model's own)."""
    f = g.model(model).dynamics
    xdot = np.array([f(x, ZU, p, ZD) for x, p in zip(X, P, strict=True)])
    return _energy_gradient(energy or model)(X, P) * xdot


#: The largest power the motor couples can inject with v = 0, b = K_m K_e / r + K_f
#: (maximised over the wheel speeds): -b sum w_i (w_i - k theta_p_dot) <= b k^2 th'^2 / 2.
BOUNDS = {"paper": "b (1 + sin^2 theta_p)^2 theta_p_dot^2 / 2 (Eq 29 EMF, Eq 8 factor k)",
          "lagrangian": "b theta_p_dot^2 / 2 (Eq 29 EMF from the absolute wheel speed)",
          "lagrangian_relative": "0 (EMF and friction on the relative speed only dissipate)"}
ENERGY = {"paper": "derivation.variants.paper_energy(): the mass matrix of Eqs 36/42, "
                   "V = M g L cos(theta_p), yaw 1/2 I_58^2/I_58(0) delta_dot^2",
          "lagrangian": "derivation.lagrange.mechanical_energy()",
          "lagrangian_relative": "derivation.lagrange.mechanical_energy()"}


def _bound(model: str, X: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The injected-power bound of BOUNDS at each state."""
    col = {n: P[:, i] for i, n in enumerate(g.PARAM_NAMES)}
    b = col["K_m"] * col["K_e"] / col["r"] + col["K_f"]
    k = {"paper": 1 + np.sin(X[:, 0]) ** 2, "lagrangian": 1.0, "lagrangian_relative": 0.0}
    return b * k[model] ** 2 * X[:, 1] ** 2 / 2


def passivity(n: int = 2000, seed: int = 0) -> dict:
    """dE/dt <= 1e-9 * sum|terms| at every sampled state (v = 0, d = 0), per model; also
    the motor-off check that E is the energy the model conserves (K_m = K_f = 0)."""
    X, P = sample_states(n, seed)
    free = P.copy()
    free[:, [g.PARAM_NAMES.index("K_m"), g.PARAM_NAMES.index("K_f")]] = 0.0
    out = {}
    for m in ALL_MODELS:
        terms = power_terms(m, X, P)
        rate, scale = terms.sum(1), np.abs(terms).sum(1)
        k = int(np.argmax(rate))
        bound = _bound(m, X, P)
        cons = power_terms(m, X, free)
        out[m] = {
            "pass": bool(np.all(rate <= 1e-9 * scale)), "n_states": n, "seed": seed,
            "worst_power": float(rate[k]), "worst_relative": float(np.max(rate / scale)),
            "worst_state": {**dict(zip(g.STATE_NAMES, map(float, X[k]), strict=True)),
                            "M_R": float(P[k, I_MR]), "L_r": float(P[k, I_LR])},
            "n_injecting": int(np.sum(rate > 1e-9 * scale)),
            "bound": BOUNDS[m], "bound_at_worst": float(bound[k]),
            "abs_emf_bound_at_worst": float(_bound("lagrangian", X, P)[k]),
            "within_bound": bool(np.all(rate <= bound + 1e-9 * scale)),
            "worst_power_pitch_travel": float(terms[:, :4].sum(1).max()),
            "worst_power_yaw": float(terms[:, 4:].sum(1).max()),
            "motor_off_max_relative_rate": float(np.max(np.abs(cons.sum(1))
                                                        / np.abs(cons).sum(1))),
            "energy": ENERGY[m]}
    naive = power_terms("paper", X, P, energy="paper_naive_yaw")[:, 4:].sum(1)
    out["paper"]["worst_power_yaw_naive_energy"] = float(naive.max())
    return out


# ---------------------------------------------------------------------------- closed loop
def closed_loop_work(sc: Scenario) -> limits.Work:
    """What :func:`closed_loop` runs at ``sc``'s duration: 7 cases x 2 plants x 2
    controllers, one plant's two runs in memory at a time."""
    return limits.runs(sc, 7 * len(MODELS) * len(PAIR), kept=len(PAIR))


def closed_loop(duration: float) -> dict:
    """The seven cases on the paper's and the Lagrangian plant (controllers and EKF: the
    paper's model) for ESMC and SMC: fell / fell_at, and the verdicts that change."""
    sc = load_case(1).with_changes(duration=duration)
    limits.check(closed_loop_work(sc), sc.limits, "the audit's closed loops",
                 "use a shorter duration")
    cases, changed = {}, []
    for n in case_numbers():
        sc = load_case(n).with_changes(duration=duration)
        row: dict = {"title": sc.title, "M_R": sc.rider.M_R, "L_r": sc.rider.L_r,
                     "paper_claim_stable": {c: getattr(paper_of(sc), f"{c.lower()}_stable")
                                            for c in PAIR}}
        for plant in MODELS:
            runs = {c: sim.simulate(sc.with_changes(model=plant), c) for c in PAIR}
            row[plant] = {c: {"fell": r.fell_at is not None, "fell_at": r.fell_at,
                              "estimate_end": [float(v) for v in r.estimate[-1]]}
                          for c, r in runs.items()}
        row["changed"] = [c for c in PAIR
                          if row["paper"][c]["fell"] != row["lagrangian"][c]["fell"]]
        changed += [f"case {n} {c}" for c in row["changed"]]
        cases[str(n)] = row
    return {"duration": duration, "controller_model": "paper", "cases": cases,
            "changed": changed}


# ---------------------------------------------------------------------------- identifiability
def identifiability() -> dict:
    """Observability ranks of (x, M_R, L_r) at the standard points (derivation.observability)."""
    out = {}
    for m, f in (("paper", Nw.state_derivative()), ("lagrangian", La.state_derivative())):
        ranks, svs = {}, {}
        for name, point in Ob.standard_points().items():
            ranks[name], sv = Ob.observability_rank(f, point)
            svs[name] = [float(s) for s in sv]
        out[m] = {**ranks, "singular_values": svs, "explanation": Ob.explain(ranks)}
    return out


def large_angle_curves(n: int = 49) -> dict:
    """The pitch and yaw points of :func:`large_angle` on a grid of 0-1.2 rad (figures)."""
    p = g.params()
    th, de = np.linspace(0.0, 1.2, n), np.linspace(0.0, 1.2, n)
    return {"rate": RATE, "theta_p": th, "delta": de,
            "pitch": [pitch_point(t, p)["values"] for t in th],
            "yaw": [yaw_point(d, p)["values"] for d in de]}


def compute(duration: float) -> tuple[dict, dict]:
    """(the seven JSON sections, extra data for the figures and the text)."""
    result = {"linearization": linearization(), "poles": poles(), "large_angle": large_angle(),
              "passivity": passivity(), "closed_loop": closed_loop(duration),
              "identifiability": identifiability(), "sensors": Id.sensor_sets()}
    return result, {"sweep": pole_sweep(), "curves": large_angle_curves(), "riders": riders()}
