"""crosscheck.md, crosscheck.json and the figures of `sbr-codegen crosscheck`: every number
from the one :class:`~sbr_codegen.studies.crosscheck.Crosscheck` the study returned."""

from __future__ import annotations

from matplotlib.figure import Figure

from sbr_codegen.runtime.manifest import INPUT_NAMES, NX, STATE_NAMES
from sbr_codegen.studies import crosscheck as C

FIGURES = ("open_loop.png", "firmware.png")
NOT_MOVED = 1e-9  # a state that moves less than this in an open-loop step did not move
LABELS = {"paper": "paper", "lagrangian": "Lagrangian", "lagrangian_relative":
          "Lagrangian (relative EMF)", "mujoco": "MuJoCo"}


def _f(v: float | None, digits: int = 4) -> str:
    return "—" if v is None else f"{v:.{digits}g}"


def _fate(o: C.Outcome) -> str:
    return "upright" if not o.fell else f"fell at {o.fell_at:.2f} s"


def _yes(v: bool | None) -> str:
    return "—" if v is None else "holds" if v else "does not hold"


def _outcome_json(o: C.Outcome) -> dict:
    return {"fell": o.fell, "fell_at": o.fell_at, "settling_time": o.settling_time,
            "max_abs_v_theta": o.max_abs_v_theta, "M_R_hat_final": o.M_R_hat_final,
            "L_r_hat_final": o.L_r_hat_final}


def as_json(r: C.Crosscheck) -> dict:
    """The JSON of the crosscheck (strict: every value finite or null)."""
    fw = r.firmware
    settings = {**r.settings, "mujoco": {k: list(v) if isinstance(v, tuple) else v
                                         for k, v in r.settings["mujoco"].items()}}
    return {
        "settings": settings,
        "riders": [{"M_R": lin.M_R, "L_r": lin.L_r, "unstable_pole": lin.unstable_pole,
                    "A": {m: a.tolist() for m, a in lin.A.items()},
                    "B": {m: b.tolist() for m, b in lin.B.items()}} for lin in r.linearisations],
        "open_loop": {resp.name: {"volts": resp.volts, "t_end": float(resp.t[-1]),
                                  "x_end": {m: x[-1].tolist() for m, x in resp.x.items()}}
                      for resp in r.responses},
        "cases": {str(c.number): {ctrl: {**_outcome_json(o),
                                         "paper_plant": _outcome_json(c.paper_plant[ctrl])}
                                  for ctrl, o in c.mujoco.items()} for c in r.cases},
        "firmware": None if fw is None else {
            "case": fw.case, "duration": fw.duration, "fell_at": fw.fell_at,
            "compiled_fell_at": fw.compiled_fell_at, "estimate_final": list(fw.estimate_final),
            "compiled_estimate_final": list(fw.compiled_estimate_final),
            "max_abs_theta_p_difference": fw.max_abs_theta_p_difference,
            "max_abs_v_theta_difference": fw.max_abs_v_theta_difference},
        "differences": {d.switch.name: {"plant": d.switch.plant, "what": d.switch.what,
                                        "cases": {str(n): {c: _outcome_json(o)
                                                           for c, o in v.items()}
                                                  for n, v in d.outcomes.items()}}
                        for d in r.differences},
        "conclusions": [{"claim": c.claim, "on_paper_plant": c.on_paper_plant,
                         "on_mujoco": c.on_mujoco, "evidence": c.evidence}
                        for c in r.conclusions],
    }


def open_loop_figure(responses: list[C.Response]) -> Figure:
    """theta_p, x_wm and delta after a voltage step on each input, every model."""
    fig = Figure(figsize=(10, 7))
    axes = fig.subplots(3, len(responses), sharex=True, squeeze=False)
    for j, resp in enumerate(responses):
        for i, col in enumerate((0, 2, 4)):
            ax = axes[i, j]
            for m, x in resp.x.items():
                ax.plot(resp.t, x[:, col], lw=1.2 if m == "mujoco" else 0.9,
                        ls="-" if m == "mujoco" else "--", label=LABELS[m])
            ax.set_ylabel(f"{STATE_NAMES[col]}")
            ax.grid(alpha=0.3)
            if max(abs(x[:, col]).max() for x in resp.x.values()) < NOT_MOVED:
                ax.set_ylim(-NOT_MOVED, NOT_MOVED)  # rounding only: no autoscaled noise
                ax.text(0.5, 0.5, "not moved", transform=ax.transAxes, ha="center")
        axes[0, j].set_title(f"{resp.volts:g} V step on {resp.name}")
        axes[-1, j].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Open loop from rest at the upright")
    fig.tight_layout()
    return fig


def firmware_figure(fw) -> Figure:
    """theta_p of the exported controller and of the compiled ESMC, both on MuJoCo."""
    fig = Figure(figsize=(8, 4))
    ax = fig.subplots()
    ax.plot(fw.t, fw.compiled_theta_p, lw=2, label="compiled ESMC on MuJoCo")
    ax.plot(fw.t, fw.theta_p, "--", lw=1, label="exported C (double) on MuJoCo")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("theta_p [rad]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"Case {fw.case}: firmware in the loop")
    fig.tight_layout()
    return fig


def _matrix_rows(lin: C.Linearisation) -> list[str]:
    rows = []
    for i, s in enumerate(STATE_NAMES):
        if i % 2 == 0:
            continue  # the kinematic rows are identities in every model
        for j, name in enumerate([*STATE_NAMES, *INPUT_NAMES]):
            vals = [lin.A[m][i, j] if j < NX else lin.B[m][i, j - NX] for m in C.MODELS]
            if any(abs(v) > 1e-9 for v in vals):
                rows.append(f"| d({s})/d({name}) | " + " | ".join(_f(v) for v in vals) + " |")
    return rows


def _ladder(r: C.Crosscheck, case: int) -> list[str]:
    rows = []
    for d in r.differences:
        o = d.outcomes.get(case)
        if o is None:
            continue
        rows.append(f"| {d.switch.name} | {d.switch.what} | " + " | ".join(
            f"{_fate(o[c])}, M̂_R {o[c].M_R_hat_final:.4g} kg, L̂_r {o[c].L_r_hat_final:.3g} m"
            if c in o else "—" for c in C.EVERY) + " |")
    return rows


def _get(r: C.Crosscheck, name: str, case: int, ctrl: str) -> C.Outcome | None:
    d = next((d for d in r.differences if d.switch.name == name), None)
    return None if d is None else d.outcomes.get(case, {}).get(ctrl)


def findings(r: C.Crosscheck) -> list[str]:
    """What differs and which switch accounts for it, in words, from the numbers."""
    out = []

    def g(name: str, case: int, ctrl: str) -> C.Outcome | None:
        return _get(r, name, case, ctrl)

    smc = [g(n, 1, "SMC") for n in ("paper", "lagrangian", "lagrangian_relative", "mujoco",
                                    "mujoco_no_yaw_manoeuvre",
                                    "lagrangian_relative_no_yaw_manoeuvre", "mujoco_creep",
                                    "mujoco_half_step", "mujoco_planar_yaw")]
    if all(o is not None and o.fell for o in smc):
        p, la, lr, mj, mj_ny, lr_ny, creep, half, yaw = (o.fell_at for o in smc)
        out.append(
            f"- **SMC's fall in case 1** is at {p:.2f} s on the paper's plant and {mj:.2f} s "
            f"on MuJoCo. Almost all of it is the pitch inertia (the paper's Eq 36 counts the "
            f"rider twice; with the physical one, the Lagrangian model, SMC falls at {la:.2f} "
            f"s); the back-EMF's reference adds {lr - la:+.3f} s; the 3-D engine "
            f"{mj - lr:+.2f} s, of which the turn is the part: without the yaw reference "
            f"MuJoCo falls at {mj_ny:.2f} s and the relative model at {lr_ny:.2f} s "
            f"(the pitch-yaw coupling of a turning 3-D body, which the planar models "
            f"drop). Creeping contacts {creep - mj:+.3f} s, half the timestep "
            f"{half - mj:+.4f} s, the planar yaw inertia {yaw - mj:+.3f} s.")
    flips: dict[tuple[str, bool], list[C.CaseResult]] = {}
    for c in r.cases:
        for ctrl in c.mujoco:
            if c.paper_plant[ctrl].fell != c.mujoco[ctrl].fell:
                flips.setdefault((ctrl, c.mujoco[ctrl].fell), []).append(c)
    for (ctrl, falls_on_mujoco), cs in flips.items():
        each = "; ".join(f"case {c.number}: {_fate(c.paper_plant[ctrl])} on the paper's plant,"
                         f" {_fate(c.mujoco[ctrl])} on MuJoCo" for c in cs)
        la = [g("lagrangian", c.number, ctrl) for c in cs]
        why = "" if None in la else "; on the Lagrangian model: " + ", ".join(
            f"case {c.number} {_fate(o)}" for c, o in zip(cs, la, strict=True)) + (
            " (the cause is the paper's pitch model, not the engine)"
            if all(o.fell == c.mujoco[ctrl].fell for c, o in zip(cs, la, strict=True)) else "")
        where = "MuJoCo" if falls_on_mujoco else "the paper's plant"
        out.append(f"- **{ctrl}** falls on {where} only ({each}){why}.")
    low = [(c.number, c) for c in r.cases if c.rider[0] == 0]
    esmc = {n: g(n, low[0][0], "ESMC") for n in ("mujoco", "mujoco_planar_yaw",
                                                 "mujoco_no_yaw_manoeuvre")} if low else {}
    if esmc and all(esmc.values()):
        out.append(
            f"- **M̂_R without a rider** (case {low[0][0]}): the EKF ends at "
            f"{esmc['mujoco'].M_R_hat_final:.3g} kg on MuJoCo (0 on every generated plant). "
            f"With the planar models' yaw inertia it ends at "
            f"{esmc['mujoco_planar_yaw'].M_R_hat_final:.3g} kg, without the yaw reference at "
            f"{esmc['mujoco_no_yaw_manoeuvre'].M_R_hat_final:.3g} kg: MuJoCo's wheels are "
            "discs with a diametral inertia M_W R²/4 each, which the EKF's yaw model "
            "(J_δ = M D²/12, Eq 5) can only read as rider mass. A fix: the wheels' "
            "diametral inertia in the EKF's yaw model.")
    up = {n: g(n, 1, "ESMC") for n in ("paper", "lagrangian_relative", "mujoco",
                                       "mujoco_planar_yaw", "mujoco_no_yaw_manoeuvre",
                                       "lagrangian_relative_no_yaw_manoeuvre",
                                       "mujoco_ekf_distrusts_yaw")}
    if all(up.values()):
        out.append(
            f"- **L̂_r at the upper limit** (case 1, true 3 m): {up['paper'].L_r_hat_final:.3g}"
            f" m on the paper's plant, {up['lagrangian_relative'].L_r_hat_final:.3g} m on the "
            f"relative Lagrangian model, {up['mujoco'].L_r_hat_final:.3g} m on MuJoCo "
            f"({up['mujoco_planar_yaw'].L_r_hat_final:.3g} m with the planar yaw inertia). "
            f"Without the yaw reference both physical plants give the same estimates "
            f"(MuJoCo {up['mujoco_no_yaw_manoeuvre'].M_R_hat_final:.4g} kg, "
            f"{up['mujoco_no_yaw_manoeuvre'].L_r_hat_final:.3g} m; relative model "
            f"{up['lagrangian_relative_no_yaw_manoeuvre'].M_R_hat_final:.4g} kg, "
            f"{up['lagrangian_relative_no_yaw_manoeuvre'].L_r_hat_final:.3g} m): the bias "
            "is the EKF's pitch model (the paper's, rider counted twice), which no true rider "
            "fits; the yaw channel pins M̂_R near the truth, so L̂_r takes the whole "
            "mismatch. Trusting the yaw channels 1e8 times less gives L̂_r "
            f"{up['mujoco_ekf_distrusts_yaw'].L_r_hat_final:.3g} m. What would fix it: an "
            "EKF on the physical pitch inertia (the Lagrangian model's J_pitch).")
    return out


def render(r: C.Crosscheck) -> str:
    """crosscheck.md."""
    L = ["# Crosscheck: the MuJoCo twin beside the generated models", "",
         f"Ts = {r.settings['Ts']:g} s, {r.settings['duration']:g} s per run; MuJoCo "
         "settings: " + ", ".join(f"{k} = {v}" for k, v in r.settings["mujoco"].items()) +
         " (`defaults.toml` [mujoco] gives each one's reason).", "",
         "## Which of the paper's conclusions hold on MuJoCo", "",
         "| conclusion | paper's plant | MuJoCo | numbers |", "|---|---|---|---|"]
    L += [f"| {c.claim} | {_yes(c.on_paper_plant)} | {_yes(c.on_mujoco)} | {c.evidence} |"
          for c in r.conclusions]
    L += ["", "## What differs, and why", "", *findings(r), "",
          "## 1. Linearisation at the upright", "",
          "| rider | " + " | ".join(LABELS[m] for m in C.MODELS) + " |",
          "|---|" + "---|" * len(C.MODELS)]
    L += [f"| {lin.M_R:g} kg, {lin.L_r:g} m (unstable pole, 1/s) | " + " | ".join(
        _f(lin.unstable_pole[m], 5) for m in C.MODELS) + " |" for lin in r.linearisations]
    for lin in r.linearisations:
        L += ["", f"A and B at {lin.M_R:g} kg, {lin.L_r:g} m (non-zero dynamic entries):", "",
              "| entry | " + " | ".join(LABELS[m] for m in C.MODELS) + " |",
              "|---|" + "---|" * len(C.MODELS), *_matrix_rows(lin)]
    L += ["", "## 2. Open-loop voltage steps", "", f"![open loop]({FIGURES[0]})", "",
          "| step | model | theta_p | x_wm | delta | at t [s] |", "|---|---|---|---|---|---|"]
    for resp in r.responses:
        L += [f"| {resp.volts:g} V on {resp.name} | {LABELS[m]} | {_f(x[-1, 0])} | "
              f"{_f(x[-1, 2])} | {_f(x[-1, 4])} | {resp.t[-1]:g} |" for m, x in resp.x.items()]
    L += ["", "## 3. The seven cases, every controller", "",
          "| case | controller | paper says | paper's plant | MuJoCo | max v_θ paper / "
          "MuJoCo [V] | M̂_R, L̂_r on MuJoCo |", "|---|---|---|---|---|---|---|"]
    for c in r.cases:
        for ctrl, o in c.mujoco.items():
            said = c.paper_says.get(ctrl)
            L.append(f"| {c.number} ({c.rider[0]:g} kg, {c.rider[1]:g} m) | {ctrl} | "
                     f"{'—' if said is None else 'stable' if said else 'falls'} | "
                     f"{_fate(c.paper_plant[ctrl])} | {_fate(o)} | "
                     f"{_f(c.paper_plant[ctrl].max_abs_v_theta, 3)} / {_f(o.max_abs_v_theta, 3)}"
                     f" | {o.M_R_hat_final:.4g} kg, {o.L_r_hat_final:.3g} m |")
    fw = r.firmware
    L += ["", "## 4. The exported controller against MuJoCo (firmware in the loop)", ""]
    if fw is None:
        L.append("Not run.")
    else:
        L += [f"Case {fw.case}, {fw.duration:g} s, `sbr-codegen export` (double) stepped "
              "against MuJoCo at Ts: "
              f"{'upright' if fw.fell_at is None else f'fell at {fw.fell_at:.3f} s'} "
              f"(compiled ESMC: {'upright' if fw.compiled_fell_at is None else 'fell'}); "
              f"max |Δθ_P| {fw.max_abs_theta_p_difference:.2g} rad, max |Δv_θ| "
              f"{fw.max_abs_v_theta_difference:.2g} V; final (M̂_R, L̂_r) "
              f"({fw.estimate_final[0]:.6g} kg, {fw.estimate_final[1]:.6g} m) against "
              f"({fw.compiled_estimate_final[0]:.6g} kg, {fw.compiled_estimate_final[1]:.6g} "
              f"m).", "", f"![firmware]({FIGURES[1]})"]
    L += ["", "## 5. Candidate differences switched off one at a time", "",
          "Every controller on the four plants, ESMC and SMC on the switches.", ""]
    for n in sorted({n for d in r.differences for n in d.outcomes}):
        L += [f"Case {n}:", "", "| rung | what | " + " | ".join(C.EVERY) + " |",
              "|---|---|" + "---|" * len(C.EVERY), *_ladder(r, n), ""]
    return "\n".join(L) + "\n"


def summary(r: C.Crosscheck) -> str:
    """The terminal lines: each conclusion with its verdict on MuJoCo."""
    return "\n".join(f"{_yes(c.on_mujoco):>13} on MuJoCo ({_yes(c.on_paper_plant)} on the "
                     f"paper's plant): {c.claim}" for c in r.conclusions)

