"""An independent model of the robot by Lagrange's method (``sympy.physics.mechanics``).

Shares only :mod:`sbr_codegen.derivation.symbols` with the paper's Newtonian model
(:mod:`sbr_codegen.derivation.newton`); nothing is imported from or copied out of it.

Generalised coordinates ``q = (theta_p, x_wm, delta)``.

Geometry (planar, as in the paper):

- The wheel centres are at height ``R`` and roll without slip, ``theta_W = x_W / R``
  (Eqs 14-15); ``x_wm`` is the mean wheel travel (Eq 20).
- Yaw kinematics of Eq 21: ``tan(delta) = (x_WL - x_WR) / D``, so
  ``x_WL = x_wm + D tan(delta)/2`` and ``x_WR = x_wm - D tan(delta)/2``.
- The chassis and the rider form one body pivoting about the axle;
  ``theta_p > 0`` tilts its top forward (+x). The chassis COG is at ``h/2`` and the
  rider's at ``c_R L_r`` up the body axis, so the combined COG is at
  ``L = (M_V h/2 + M_R c_R L_r) / M`` (Eq 27), position ``(x_wm + L sin, R + L cos)``.
- Yaw does not turn the pitch plane: like the paper, the body's yaw enters only as
  ``J_delta delta_dot^2 / 2`` (no gyroscopic or centrifugal pitch-yaw coupling).

Inertia choices (the one place they are stated; ``INERTIAS`` holds them, with the
nominal numbers at ``M_R = 80 kg``, ``L_r = 1.8 m``):

- ``J_v`` = 1.49 kg m^2 (Eq 25) is read as the chassis' inertia about its own COG
  (the paper gives it from a CAD model without an axis; a uniform 30 kg, 1.03 m rod would
  have 2.65 about its centre and 10.6 about its end, so 1.49 is an about-COG figure).
  Moved to the axle: ``J_v + M_V (h/2)^2`` = 9.447.
- Rider: a uniform rod of length ``L_r`` about its own COG, ``M_R L_r^2 / 12`` = 21.6,
  with the COG at ``c_R L_r`` = 0.99 m (Eq 27's point); moved to the axle:
  ``M_R L_r^2/12 + M_R (c_R L_r)^2`` = 100.008.
- Pitch inertia about the axle: the sum, ``J_pitch`` = 109.455.
  The paper's Eq 36 uses ``J_v + M_R L_r^2/3 + M L^2`` = 169.33 instead: ``M_R L_r^2/3``
  is already the rider rod about its end (the axle), and ``M L^2`` adds the rider's
  (and the chassis') point mass a second time, so the rider is counted twice.
- Wheels: uniform discs, ``J_w = M_W R^2 / 2`` = 0.06 (Eq 23), each rolling, so each
  wheel carries the effective mass ``M_W + J_w/R^2 = 3 M_W / 2`` along x.
- Yaw: the paper's ``J_delta = M D^2 / 12`` = 2.112 (Eq 5, the body as a rod of length
  ``D`` about its centre), kept as the paper's choice; the wheels' yaw share follows
  from their kinetic energy through the tan-geometry (0.518 at ``delta = 0``).

Motor (Eqs 28-31, 43-47 with ``L_i = 0``): ``C = K_m (v - K_e omega)/r - K_f omega``,
acting as an internal couple between chassis and wheel, virtual work
``C_L (d theta_WL - d theta_p) + C_R (d theta_WR - d theta_p)``. ``omega`` is the wheel
speed ``theta_W_dot`` (``back_emf="absolute"``, the paper's Eq 29) or the speed of the
wheel relative to the chassis, ``theta_W_dot - theta_p_dot`` (``back_emf="relative"``,
what a chassis-mounted motor measures). Voltages ``v_l = (v_theta + v_delta)/2``,
``v_r = (v_theta - v_delta)/2`` (Eqs 50-51). The disturbances ``f_dp`` (at the body COG)
and ``f_dl``, ``f_dr`` (at the wheel centres) are horizontal forces.

Energy: with ``u = d = 0`` the rate of ``E`` is the power of the motor couples,
``-b sum omega_i (theta_Wi_dot - theta_p_dot)``, ``b = K_m K_e/r + K_f``. It is ``<= 0``
for ``back_emf="relative"`` only; with the paper's absolute EMF it is positive whenever
the chassis pitches faster than the wheels turn (at most ``b theta_p_dot^2 / 2``).

Differences from the paper's model (:mod:`sbr_codegen.derivation.newton`), all structural:

- pitch inertia ``J_pitch`` instead of Eq 36's (above); with Eq 36's value substituted the
  linearisation about the upright equals the paper's in every entry;
- the paper's pitch equation carries the motor torque as ``C_theta (1 + sin^2 theta_p)``
  (the "force" ``F_Ctheta = C/L sin theta_p`` of Eqs 8-9); an internal couple gives just
  ``C_theta`` (same at ``theta_p = 0``);
- yaw: the paper's Eq 4 turns ``H_L - H_R`` through the lever ``D/2`` while the wheels
  move apart by ``D sec^2(delta) d delta`` (Eq 57); by virtual work the body term is
  ``J_delta cos^2(delta)`` relative to the paper's ``J_delta`` (same at ``delta = 0``).
"""

from __future__ import annotations

from functools import cache

import sympy as sp
from sympy.physics import mechanics as me

from sbr_codegen.derivation import symbols as S

M = S.M_R + S.M_V
L = (S.M_V * S.h / 2 + S.M_R * S.c_R * S.L_r) / M  # Eq 27
J_w = S.M_W * S.R**2 / 2  # Eq 23
J_delta = M * S.D**2 / 12  # Eq 5
J_rider_cog = S.M_R * S.L_r**2 / 12
J_chassis_axle = S.J_v + S.M_V * (S.h / 2) ** 2
J_rider_axle = J_rider_cog + S.M_R * (S.c_R * S.L_r) ** 2

#: Every inertia choice: name -> (expression in table constants, reason).
INERTIAS: dict[str, tuple[sp.Expr, str]] = {
    "J_v": (S.J_v, "chassis about its own COG at h/2 (Eq 25, CAD value; axis not given)"),
    "J_chassis_axle": (J_chassis_axle, "chassis moved to the axle, parallel-axis theorem"),
    "J_rider_cog": (J_rider_cog, "rider as a uniform rod of length L_r about its COG"),
    "J_rider_axle": (J_rider_axle, "rider moved to the axle: COG at c_R L_r (Eq 27)"),
    "J_pitch": (J_chassis_axle + J_rider_axle, "whole body about the axle, sum of the two"),
    "J_paper_eq36": (S.J_v + S.M_R * S.L_r**2 / 3 + M * L**2,
                     "the paper's Eq 36 coefficient, for comparison: counts the rider twice"),
    "J_w": (J_w, "wheel as a uniform disc about its axle (Eq 23)"),
    "J_delta": (J_delta, "body about the vertical axis as a rod of length D (Eq 5)"),
}

BACK_EMF = ("absolute", "relative")

q_th, q_x, q_de = me.dynamicsymbols("theta_p x_wm delta")
_t = me.dynamicsymbols._t
_QS = (q_th, q_x, q_de)
_QDDOT = S.STATE_DOT[1::2]  # (theta_p_ddot, x_wm_ddot, delta_ddot)
_TO_STATE = [  # highest derivatives first
    *((q.diff(_t, 2), s) for q, s in zip(_QS, _QDDOT, strict=True)),
    *((q.diff(_t), s) for q, s in zip(_QS, S.STATE[1::2], strict=True)),
    *zip(_QS, S.STATE[::2], strict=True),
]


def _to_state(expr: sp.Expr) -> sp.Expr:
    """Time functions and their derivatives -> STATE symbols (highest order first)."""
    return expr.subs(_TO_STATE)


def _motor_torque(v: sp.Expr, omega: sp.Expr) -> sp.Expr:
    """Eqs 28-31, 43-47 with L_i = 0: C = K_m (v - K_e omega)/r - K_f omega."""
    return S.K_m * (v - S.K_e * omega) / S.r - S.K_f * omega


@cache
def _system(back_emf: str) -> tuple[me.ReferenceFrame, list[me.RigidBody], list, sp.Expr]:
    """Inertial frame, bodies (with potential energies), force list, yaw kinetic energy."""
    if back_emf not in BACK_EMF:
        raise ValueError(f"back_emf must be one of {BACK_EMF}, not {back_emf!r}")
    N = me.ReferenceFrame("N")  # x forward along the ground, y its normal; rotations about N.z
    up = sp.sin(S.alpha_slope) * N.x + sp.cos(S.alpha_slope) * N.y  # against gravity
    O = me.Point("O")
    O.set_vel(N, 0)
    axle = O.locatenew("A", q_x * N.x + S.R * N.y)
    axle.set_vel(N, axle.pos_from(O).dt(N))
    B = N.orientnew("B", "Axis", (-q_th, N.z))  # theta_p > 0: top towards +x
    bodies, forces = [], []

    def part(name: str, mass: sp.Expr, height: sp.Expr, j_cog: sp.Expr) -> me.Point:
        """A point of the body at ``height`` up its axis, with a rigid part there."""
        p = axle.locatenew(name, height * B.y)
        p.v2pt_theory(axle, N, B)
        if mass != 0:
            body = me.RigidBody(name, p, B, mass, (me.inertia(B, 0, 0, j_cog), p))
            body.potential_energy = mass * S.g * p.pos_from(O).dot(up)
            bodies.append(body)
        return p

    part("chassis", S.M_V, S.h / 2, S.J_v)
    part("rider", S.M_R, S.c_R * S.L_r, J_rider_cog)
    cog = part("cog", 0, L, 0)  # the combined COG (Eq 27): where f_dp acts
    forces.append((cog, S.f_dp * N.x))

    v_side = {+1: (S.v_theta + S.v_delta) / 2, -1: (S.v_theta - S.v_delta) / 2}  # Eqs 50-51
    for side, f_d in ((+1, S.f_dl), (-1, S.f_dr)):
        x_w = q_x + side * S.D * sp.tan(q_de) / 2  # Eq 21
        frame = N.orientnew(f"W{side}", "Axis", (-x_w / S.R, N.z))  # theta_W = x_W/R
        centre = O.locatenew(f"C{side}", x_w * N.x + S.R * N.y)
        centre.set_vel(N, centre.pos_from(O).dt(N))
        wheel = me.RigidBody(f"wheel{side}", centre, frame, S.M_W,
                             (me.inertia(frame, 0, 0, J_w), centre))
        wheel.potential_energy = S.M_W * S.g * centre.pos_from(O).dot(up)
        bodies.append(wheel)
        omega = x_w.diff(_t) / S.R
        if back_emf == "relative":
            omega = omega - q_th.diff(_t)
        torque = _motor_torque(v_side[side], omega)
        # Internal couple: +torque on the wheel (towards +theta_W), reaction on the chassis.
        forces += [(frame, -torque * N.z), (B, torque * N.z), (centre, f_d * N.x)]
    yaw_ke = J_delta * q_de.diff(_t) ** 2 / 2  # Eq 5, planar yaw of the body
    return N, bodies, forces, yaw_ke


@cache
def state_derivative(back_emf: str = "absolute") -> list[sp.Expr]:
    """x_dot in STATE order from Lagrange's equations, solved explicitly (:func:`_solve`).

    ``back_emf`` is "absolute" (Eq 29: EMF from the wheel speed) or "relative"
    (EMF and friction from the wheel speed relative to the chassis).
    """
    N, bodies, forces, yaw_ke = _system(back_emf)
    lagrangian = me.Lagrangian(N, *bodies) + yaw_ke
    lm = me.LagrangesMethod(lagrangian, _QS, forcelist=forces, frame=N)
    lm.form_lagranges_equations()
    th_dd, x_dd, de_dd = _solve(lm.mass_matrix.applyfunc(_to_state),
                                lm.forcing.applyfunc(_to_state))
    return [S.theta_p_dot, th_dd, S.x_wm_dot, x_dd, S.delta_dot, de_dd]


def _solve(mass: sp.Matrix, forcing: sp.Matrix) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """q_ddot from mass * q_ddot = forcing, explicitly.

    The yaw row decouples (checked), so the 2x2 pitch/translation block is inverted by
    Cramer's rule with an expanded determinant and the yaw row is one division. (A
    cancel of the 3x3 LU solution gives the same result but takes ~17 s.)
    """
    if any(mass[i, 2] != 0 or mass[2, i] != 0 for i in (0, 1)):
        raise ValueError("expected yaw to decouple from pitch/translation")
    (m11, m12), (m21, m22) = mass[:2, :2].tolist()
    det = sp.expand(m11 * m22 - m12 * m21)
    th_dd = sp.expand(m22 * forcing[0] - m12 * forcing[1]) / det
    x_dd = sp.expand(m11 * forcing[1] - m21 * forcing[0]) / det
    return th_dd, x_dd, sp.cancel(forcing[2] / mass[2, 2])


@cache
def mechanical_energy() -> sp.Expr:
    """Total kinetic + potential energy in STATE and table constants."""
    N, bodies, _, yaw_ke = _system("absolute")
    kinetic = sum(b.kinetic_energy(N) for b in bodies) + yaw_ke
    potential = sum(b.potential_energy for b in bodies)
    return _to_state(kinetic + potential)
