"""`sbr-codegen audit [--out DIR] [--json] [--closed-loop-duration S]`.

Audits the paper's model (Eqs 3-58, :mod:`derivation.newton`) against the independent
Lagrangian model (:mod:`derivation.lagrange`) through the generated C functions, in six
sections: linearization, poles, large_angle, passivity, closed_loop, identifiability
(computed in :mod:`sbr_codegen.audit_sections`). Findings are reported, not failed:
the exit status is 0, or 2 on bad usage.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sbr_codegen import atomic  # noqa: E402
from sbr_codegen import audit_sections as A  # noqa: E402
from sbr_codegen import generated as g  # noqa: E402
from sbr_codegen.scenario import CONTROLLERS, ScenarioError, load_case  # noqa: E402

SECTIONS = ("linearization", "poles", "large_angle", "passivity", "closed_loop",
            "identifiability")
FIGURES = ("unstable_pole.png", "large_angle.png")
PROG = "sbr-codegen audit"


def _duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; expected a duration > 0 s")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, help="write audit.md, audit.json and figures here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--closed-loop-duration", type=_duration, default=60.0, metavar="S",
                   help="duration of each closed-loop run [s] (default 60)")


def compute(duration: float) -> tuple[dict, dict]:
    """(the six JSON sections, extra data for the figures)."""
    result = {"linearization": A.linearization(), "poles": A.poles(),
              "large_angle": A.large_angle(), "passivity": A.passivity(),
              "closed_loop": A.closed_loop(duration), "identifiability": A.identifiability()}
    return result, {"sweep": A.pole_sweep()}


def run(args: argparse.Namespace) -> int:
    try:
        if load_case(1).with_changes(duration=args.closed_loop_duration).n_steps < 1:
            raise ScenarioError(f"--closed-loop-duration {args.closed_loop_duration:g} is "
                                "shorter than one sampling period")
    except ScenarioError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        print(f"{PROG}: error: --out {args.out} exists and is not a folder", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    result, extra = compute(args.closed_loop_duration)
    if args.out is not None:
        write(args.out, result, extra)
    if args.json:
        print(to_json(result), end="")
    else:
        print(summary(result))
    where = f"; wrote {args.out / 'audit.md'}" if args.out is not None else ""
    print(f"{PROG}: done in {time.perf_counter() - t0:.1f} s{where}", file=sys.stderr)
    return 0


def to_json(obj: dict) -> str:
    return json.dumps(obj, indent=1, default=float) + "\n"


def write(out: Path, result: dict, extra: dict) -> None:
    """audit.json, audit.md and the figures, each written atomically."""
    pole_figure(extra["sweep"], out / FIGURES[0])
    large_angle_figure(out / FIGURES[1])
    atomic.write_text(out / "audit.json", to_json(result))
    atomic.write_text(out / "audit.md", render(result, extra))


# ------------------------------------------------------------------------------ figures
def _save(fig, path: Path) -> None:
    atomic.write_with(path, lambda p: fig.savefig(p, dpi=110, format="png"))
    plt.close(fig)


def pole_figure(sweep: dict, path: Path) -> None:
    """Unstable pole of A against M_R (a few L_r) and L_r (a few M_R), both models."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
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
    _save(fig, path)


def large_angle_figure(path: Path) -> None:
    """theta_p_ddot and its voltage gain against theta_p; yaw gain against delta."""
    p = g.params()
    th, de = np.linspace(0.0, 1.2, 49), np.linspace(0.0, 1.2, 49)
    pitch = [A.pitch_point(t, p)["values"] for t in th]
    yaw = [A.yaw_point(d, p)["values"] for d in de]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    panels = ((axes[0], pitch, th, "theta_p_ddot(u=0)", "theta_p [rad]",
               ("paper", "lagrangian", "paper_lagrangian_inertia")),
              (axes[1], pitch, th, "dtheta_p_ddot/dv_theta", "theta_p [rad]",
               ("paper", "lagrangian", "paper_lagrangian_inertia",
                "paper_lagrangian_inertia_no_sin2")),
              (axes[2], yaw, de, "ddelta_ddot/dv_delta", "delta [rad]",
               ("paper", "lagrangian", "paper_J_delta_cos2")))
    for ax, values, grid, q, xlabel, names in panels:
        for k, name in enumerate(names):
            ax.plot(grid, [v[name][q] for v in values], ("-", "--", ":", "-.")[k], label=name)
        ax.set_xlabel(xlabel)
        ax.set_title(q, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Nominal rider, rate {A.RATE:g} rad/s; variants: the paper's model with a "
                 "cause removed")
    fig.tight_layout()
    _save(fig, path)


# ------------------------------------------------------------------------------ text
def _f(v: float | None, digits: int = 5) -> str:
    return "—" if v is None else f"{v:.{digits}g}"


def _pole(z: list[float]) -> str:
    re, im = z
    return f"{re:.4g}" if im == 0 else f"{re:.4g}{im:+.4g}j"


def _rate(name: str) -> str:
    """The name of d(name)/dt: theta_p -> theta_p_dot, theta_p_dot -> theta_p_ddot."""
    return name.removesuffix("_dot") + "_ddot" if name.endswith("_dot") else name + "_dot"


def _fell(r: dict) -> str:
    return f"fell at {r['fell_at']:.3f} s" if r["fell"] else "upright"


def _crossings(sweep: dict) -> list[str]:
    """Where on the L_r sweep the paper's unstable pole is the larger one."""
    L = []
    for mr in sorted({v for _, v in sweep["vs_L_r"]}):
        above = sweep["L_r"][sweep["vs_L_r"][("paper", mr)] > sweep["vs_L_r"][("lagrangian", mr)]]
        where = f"L_r <= {above.max():.2f} m" if above.size else "no L_r in 0-3 m"
        L.append(f"- M_R = {mr:g} kg: the paper's unstable pole is the larger for {where} "
                 "(there Eq 36's J + M L², with the chassis at the combined COG, is below "
                 "J_pitch)." if above.size else f"- M_R = {mr:g} kg: the Lagrangian's "
                 "unstable pole is the larger over the whole sweep.")
    return L + [""]


def render(r: dict, extra: dict) -> str:
    """audit.md: every number below comes from the same run as audit.json."""
    L = ["# Audit: the paper's model against the independent Lagrangian model", "",
         "Generated by `sbr-codegen audit`. `paper` is the paper's Newtonian model (Eqs 3-58, "
         "`derivation/newton.py`); `lagrangian` the independent model by Lagrange's method "
         "(`derivation/lagrange.py`, absolute back-EMF as Eq 29); `lagrangian_relative` the "
         "same with the EMF of the wheel speed relative to the chassis. All values come from "
         "the generated C functions unless marked *rebuilt* (SymPy, from the paper's Eqs 36, "
         "42 and 48).", ""]
    L += _render_linearization(r["linearization"])
    L += ["## 2. Poles of A (upright)", "", "| model | rider | eigenvalues (largest real first) |",
          "|---|---|---|"]
    for m, by_rider in r["poles"].items():
        for rider, ev in by_rider.items():
            L.append(f"| {m} | {rider} | {', '.join(_pole(z) for z in ev)} |")
    L += ["", "The unstable pole against the rider (solid: paper, dashed: Lagrangian):", "",
          f"![unstable pole]({FIGURES[0]})", ""] + _crossings(extra["sweep"])
    L += _render_large_angle(r["large_angle"])
    L += _render_passivity(r["passivity"])
    L += _render_closed_loop(r["closed_loop"])
    L += ["## 6. Identifiability of (M_R, L_r) from the six measured states", "",
          "Hermann-Krener rank of the observability matrix of xa = (x, M_R, L_r) "
          "(`derivation/observability.py`; full rank 8).", "",
          "| model | generic | rest | no_rider | yaw_only |", "|---|---|---|---|---|"]
    for m, v in r["identifiability"].items():
        L.append(f"| {m} | {v['generic']} | {v['rest']} | {v['no_rider']} | {v['yaw_only']} |")
    for m, v in r["identifiability"].items():
        L += ["", f"What it means for the EKF ({m} model):", ""]
        L += [f"- {line}" for line in v["explanation"].splitlines()]
    return "\n".join(L) + "\n"


def _render_linearization(lin: dict) -> list[str]:
    L = ["## 1. Linearization about the upright (x = 0, u = 0, d = 0)", "",
         "A = df/dx and B = df/du from the generated `dynamics_jacobians`; entries that are "
         "zero in both models are left out; *equal* means |a - b| <= 1e-12 max(|a|, |b|).", ""]
    riders = A.riders()
    for rider, (mr, lr) in riders.items():
        L += [f"### {rider} rider ({mr:g} kg, {lr:g} m)", "",
              "| entry | paper | lagrangian | rel. difference |", "|---|---|---|---|"]
        for mat, cols in (("A", g.STATE_NAMES), ("B", g.INPUT_NAMES)):
            a, b = (np.array(lin[m][rider][mat]) for m in A.MODELS)
            for i, j in zip(*np.nonzero((a != 0) | (b != 0)), strict=True):
                diff = "equal" if A.is_equal(a[i, j], b[i, j]) else \
                    f"{A.rel_diff(a[i, j], b[i, j]):.3g}"
                L.append(f"| {mat}: d {_rate(g.STATE_NAMES[i])} / d {cols[j]} | "
                         f"{a[i, j]:.6g} | {b[i, j]:.6g} | {diff} |")
        L.append("")
    return L


def _render_large_angle(la: dict) -> list[str]:
    L = ["## 3. Large angles, and the cause of each difference", "",
         "At the upright the models differ only through the pitch inertia: the paper's Eq 36 "
         "uses J_v + M_R L_r²/3 + M L², the Lagrangian J_pitch about the axle. The paper's "
         "linearisation recomputed with J_v moved so that Eq 36's inertia equals J_pitch:", "",
         "| rider | J_pitch (Lagrangian) | Eq 36 (paper) | dθ̈/dθ paper | dθ̈/dθ Lagrangian | "
         "dθ̈/dθ paper with J_pitch | max rel. diff. A, B before → after | yaw rows |",
         "|---|---|---|---|---|---|---|---|"]
    for rider, u in la["upright"].items():
        d = u["dtheta_ddot_dtheta"]
        L.append(f"| {rider} | {u['J_pitch_lagrangian']:.6g} | {u['J_pitch_paper_eq36']:.6g} | "
                 f"{d['paper']:.5g} | {d['lagrangian']:.5g} | "
                 f"{d['paper_with_lagrangian_inertia']:.5g} | "
                 f"{u['max_rel_diff_before']:.3g} → {u['max_rel_diff_after']:.2g} | "
                 f"{'equal' if u['yaw_rows_equal'] else 'differ'} |")
    L += ["", f"Away from the upright (nominal rider, rate {la['rate']:g} rad/s, unit voltage "
          "1 V on v_θ and v_δ). Columns after the two models: the change of the paper's value "
          "when each cause is removed in turn (pitch inertia, then the (1 + sin² θ_P) that "
          "F_Cθ of Eq 8 puts on C_θ); the residual is what is left (zero means the causes "
          "explain the whole difference). The back-EMF column is lagrangian_relative − "
          "lagrangian (Eq 29's absolute speed vs the speed relative to the chassis).", ""]
    keys = list(la["pitch"][0]["attribution"])
    for pt in la["pitch"]:
        L += [f"### θ_P = {pt['theta_p']:g} rad, θ̇_P = {la['rate']:g} rad/s "
              f"(rebuilt paper model vs generated: {pt['rebuild_error']:.1g}; all three "
              f"causes removed vs lagrangian_relative: {pt['residual_vs_relative']:.1g})", "",
              *_attribution_table(pt, A.PITCH_Q, keys), ""]
    keys = list(la["yaw"][0]["attribution"])
    for pt in la["yaw"]:
        L += [f"### δ = {pt['delta']:g} rad, δ̇ = {la['rate']:g} rad/s", "",
              *_attribution_table(pt, A.YAW_Q, keys), ""]
    return L + [f"![large angle]({FIGURES[1]})", ""]


def _attribution_table(pt: dict, quantities, keys: list[str]) -> list[str]:
    """Rows: each quantity in both models and the part of the difference per cause."""
    rows = ["| quantity | paper | lagrangian | " + " | ".join(A.CAUSES[k] for k in keys) + " |",
            "|---|---|---|" + "---|" * len(keys)]
    for q in quantities:
        rows.append(f"| {q} | {_f(pt['values']['paper'][q])} | "
                    f"{_f(pt['values']['lagrangian'][q])} | "
                    + " | ".join(_f(pt["attribution"][k][q], 3) for k in keys) + " |")
    return rows


def _render_passivity(ps: dict) -> list[str]:
    L = ["## 4. Passivity (v = 0, d = 0)", "",
         f"dE/dt = ∇E · f(x) at {ps['paper']['n_states']} seeded states (seed "
         f"{ps['paper']['seed']}: |θ_P|, |δ| < 1.2 rad, rates ±5, M_R 0-250 kg, L_r 0-3 m), "
         "f from the generated dynamics, ∇E by SymPy. Pass iff dE/dt <= 1e-9 Σ|terms| "
         "everywhere. The motor-off column checks that E is the energy the model conserves "
         "with K_m = K_f = 0.", "",
         "| model | pass | states injecting | worst dE/dt [W] | bound there [W] | within bound "
         "| worst state (θ_P, θ̇_P, ẋ_wm, δ, δ̇; M_R, L_r) | motor off: max abs(dE/dt) / scale |",
         "|---|---|---|---|---|---|---|---|"]
    for m, v in ps.items():
        s = v["worst_state"]
        state = (f"{s['theta_p']:.3f}, {s['theta_p_dot']:.3f}, {s['x_wm_dot']:.3f}, "
                 f"{s['delta']:.3f}, {s['delta_dot']:.3f}; {s['M_R']:.1f} kg, {s['L_r']:.2f} m")
        L.append(f"| {m} | {'yes' if v['pass'] else 'no'} | {v['n_injecting']} | "
                 f"{v['worst_power']:.4g} | {v['bound_at_worst']:.4g} | "
                 f"{'yes' if v['within_bound'] else 'no'} | {state} | "
                 f"{v['motor_off_max_relative_rate']:.1g} |")
    p = ps["paper"]
    L += ["", "Energies and bounds (b = K_m K_e / r + K_f):", ""]
    L += [f"- {m}: E = {v['energy']}; bound {v['bound']}." for m, v in ps.items()]
    L += ["", "For the paper's model, E is defined from its own equations: the pitch/travel "
          "kinetic energy is the quadratic form of the mass matrix of Eqs 36 and 42 "
          "(1/2[(J + M L²) θ̇² + 2 M L cos θ θ̇ ẋ + (M + 3 M_W) ẋ²]) with V = M g L cos θ; "
          "Eq 58's yaw equation is not Lagrange's form for its own inertia I_58 = J_δ + "
          "(3 M_W/4) D² sec² δ, but it conserves 1/2 I_58²/I_58(0) δ̇², used here "
          "(with 1/2 I_58 δ̇² instead, the yaw part alone reaches "
          f"{p['worst_power_yaw_naive_energy']:.4g} W). "
          f"Worst pitch/travel part: {p['worst_power_pitch_travel']:.4g} W; worst yaw part: "
          f"{p['worst_power_yaw']:.2g} W. At the paper's worst state the absolute-EMF bound "
          f"alone (b θ̇_P²/2) is {p['abs_emf_bound_at_worst']:.4g} W, so the worst power is "
          f"{p['worst_power'] / p['abs_emf_bound_at_worst']:.3g} times it: the (1 + sin² θ_P) "
          "on C_θ amplifies the energy the absolute back-EMF (Eq 29) can inject.", ""]
    return L


def _render_closed_loop(cl: dict) -> list[str]:
    L = ["## 5. Closed loop on the Lagrangian plant", "",
         f"The seven cases, {cl['duration']:g} s each, plant switched to `lagrangian`; "
         "controllers and EKF keep the paper's model. Final EKF estimate (M̂_R, L̂_r) of the "
         "ESMC run in brackets.", "",
         "| case | rider | paper's claim (ESMC / SMC) | paper plant ESMC | SMC | "
         "Lagrangian plant ESMC | SMC | verdict changes |", "|---|---|---|---|---|---|---|---|"]
    for n, row in cl["cases"].items():
        claim = " / ".join({True: "stable", False: "falls", None: "—"}[
            row["paper_claim_stable"][c]] for c in CONTROLLERS)
        cells = []
        for plant in A.MODELS:
            e = row[plant]["ESMC"]["estimate_end"]
            cells += [f"{_fell(row[plant]['ESMC'])} ({e[0]:.1f} kg, {e[1]:.2f} m)",
                      _fell(row[plant]["SMC"])]
        L.append(f"| {n} | {row['M_R']:g} kg, {row['L_r']:g} m | {claim} | "
                 + " | ".join(cells) + f" | {', '.join(row['changed']) or 'none'} |")
    L += ["", "Verdicts that change: " + (", ".join(cl["changed"]) or "none") + ".", ""]
    for plant in A.MODELS:
        err = {n: row[plant]["ESMC"]["estimate_end"][1] - row["L_r"]
               for n, row in cl["cases"].items()}
        n = max(err, key=lambda k: abs(err[k]))
        L.append(f"- {plant} plant: largest final error of the ESMC run's L̂_r is "
                 f"{err[n]:+.3g} m (case {n}, true L_r = {cl['cases'][n]['L_r']:g} m).")
    return L + [""]


def summary(r: dict) -> str:
    """The terminal summary (the full tables are in audit.md)."""
    L = ["linearization (upright, generated Jacobians):"]
    for rider, u in r["large_angle"]["upright"].items():
        d = u["dtheta_ddot_dtheta"]
        L.append(f"  {rider:<7} d theta_ddot/d theta: paper {d['paper']:.4g}, lagrangian "
                 f"{d['lagrangian']:.4g}; pitch inertia Eq36 {u['J_pitch_paper_eq36']:.4g} "
                 f"vs {u['J_pitch_lagrangian']:.4g}; with it swapped max rel diff "
                 f"{u['max_rel_diff_after']:.1g}; yaw rows "
                 f"{'equal' if u['yaw_rows_equal'] else 'differ'}")
    L.append("poles (unstable):")
    for rider in A.riders():
        L.append(f"  {rider:<7} " + ", ".join(
            f"{m} {r['poles'][m][rider][0][0]:.4g}" for m in A.MODELS))
    L.append(f"large_angle (nominal rider, rate {A.RATE:g}):")
    for pt in r["large_angle"]["pitch"]:
        a, q = pt["attribution"], "theta_p_ddot(u=1V)"
        L.append(f"  theta_p {pt['theta_p']:g}: theta_ddot paper {pt['values']['paper'][q]:.4g}"
                 f" lagrangian {pt['values']['lagrangian'][q]:.4g}; gain paper "
                 f"{pt['values']['paper']['dtheta_p_ddot/dv_theta']:.4g} lagrangian "
                 f"{pt['values']['lagrangian']['dtheta_p_ddot/dv_theta']:.4g}; from sin^2 "
                 f"factor {a['sin2_factor']['dtheta_p_ddot/dv_theta']:.3g};"
                 f" residual {a['residual'][q]:.1g}")
    for pt in r["large_angle"]["yaw"]:
        v = pt["values"]
        L.append(f"  delta {pt['delta']:g}: yaw gain paper {v['paper']['ddelta_ddot/dv_delta']:.4g}"
                 f" lagrangian {v['lagrangian']['ddelta_ddot/dv_delta']:.4g}, paper with J_delta"
                 f" cos^2 {v['paper_J_delta_cos2']['ddelta_ddot/dv_delta']:.4g}")
    L.append("passivity (v = 0):")
    for m, v in r["passivity"].items():
        L.append(f"  {m:<19} {'pass' if v['pass'] else 'FAIL'}: worst dE/dt "
                 f"{v['worst_power']:.4g} W at theta_p_dot {v['worst_state']['theta_p_dot']:.3g}"
                 f" (bound {v['bound_at_worst']:.4g} W), {v['n_injecting']} states inject")
    cl = r["closed_loop"]
    L.append(f"closed_loop ({cl['duration']:g} s, paper plant -> lagrangian plant):")
    for n, row in cl["cases"].items():
        est = [row[m]["ESMC"]["estimate_end"] for m in A.MODELS]
        L.append(f"  case {n}: " + "; ".join(
            f"{c} {_fell(row['paper'][c])} -> {_fell(row['lagrangian'][c])}"
            for c in CONTROLLERS) + f"; ESMC's EKF ends at ({est[0][0]:.1f} kg, "
            f"{est[0][1]:.2f} m) -> ({est[1][0]:.1f} kg, {est[1][1]:.2f} m)")
    L.append("  verdicts that change: " + (", ".join(cl["changed"]) or "none"))
    L.append("identifiability (rank of 8):")
    for m, v in r["identifiability"].items():
        L.append(f"  {m:<10} " + ", ".join(f"{k} {v[k]}" for k in
                                           ("generic", "rest", "no_rider", "yaw_only")))
    L += ["  " + line for line in r["identifiability"]["paper"]["explanation"].splitlines()]
    return "\n".join(L)
