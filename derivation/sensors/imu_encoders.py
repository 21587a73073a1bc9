"""A robot's sensors: a two-axis gyro, a two-axis accelerometer and two wheel encoders.

The IMU sits on the chassis axis at ``h_imu`` above the axle (the paper's Section 2: "An
inertial measurement unit (IMU) is embedded in the center of robot's chassis"). Its axes
are the chassis's: x forward (along the heading when upright), y to the left (the axle),
z up the chassis axis. The paper's pitch theta_p is positive top forward, a rotation about
+y; its yaw delta grows in a turn to the right (Eq 21: the left wheel runs ahead), a
rotation about the ground's normal -z, so the heading angle about +z is -delta.

The IMU's board may be pitched on its bracket: its axes are the chassis's rotated by the
table's ``theta_offset`` about y (positive forward, as theta_p), x_i = cos(theta_offset) x
- sin(theta_offset) z and z_i = sin(theta_offset) x + cos(theta_offset) z, so y_i = y, and
in the ground frame the IMU's axes are at the pitch theta_p + theta_offset. A constant
rotation leaves the angular velocity omega unchanged; a gyro reads omega along its own axis.

- ``gyro_pitch`` = omega . y_i = omega . y = theta_p_dot (+ its bias): the offset turns the
  IMU about this very axis, so the pitch gyro does not see it;
- ``gyro_yaw`` = omega . z_i: the body turns at theta_p_dot about y (y . z_i = 0) and at
  -delta_dot about the ground's normal n, and n . z_i = cos(theta_p + theta_offset), so
  -delta_dot cos(theta_p + theta_offset) (+ its bias): the offset tilts the yaw gyro's axis
  away from the normal, a change of second order in it (cos);
- ``accel_x``, ``accel_z``: the specific force (acceleration minus gravity, what an
  accelerometer reads) at the IMU along its axes x_i, z_i: the chassis frame's (f_x, f_z)
  below rotated by theta_offset, (f_x cos(theta_offset) - f_z sin(theta_offset),
  f_x sin(theta_offset) + f_z cos(theta_offset)) -- at theta_offset = 0 exactly the
  chassis frame's, operation for operation. The IMU's position in the ground
  frame of the free-body equations (x along the slope, y normal to it) is
  (x_wm + h_imu sin(theta_p), h_imu cos(theta_p)) above the axle (Eqs 10, 13 with
  h_imu for L), differentiated twice, gravity (G_X, G_Y) of the free-body equations; the
  yaw rate adds the centripetal -h_imu sin(theta_p) delta_dot^2 along the heading (the IMU
  leads the axle by h_imu sin(theta_p)). theta_p_ddot and x_wm_ddot are the model's Eqs
  52-53 at the current input in the EKF's h, the plant's own accelerations in a
  simulated reading;
- ``encoder_left``, ``encoder_right``: each wheel's angle relative to the chassis (what a
  motor-shaft encoder on the chassis reads), theta_W - theta_p = x_W / R - theta_p
  (Eqs 14-15) with x_WL, x_WR of Eq 21 (x_wm +- D tan(delta) / 2); incremental: they read
  zero at the start, in whole counts.

Bias states: a constant-plus-random-walk offset of each gyro (``b_gyro_pitch``,
``b_gyro_yaw``), appended to the EKF's state when the scenario's ``[sensors] bias_states``
asks for it.
"""

from __future__ import annotations

import sympy as sp

from sbr_codegen.derivation import newton as N
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.sensors import Bias, Channel, SensorSet

b_gyro_pitch, b_gyro_yaw = sp.symbols("b_gyro_pitch b_gyro_yaw", real=True)


def specific_force() -> tuple[sp.Expr, sp.Expr]:
    """(f_x, f_z): the specific force at the IMU along the chassis's x and z axes.

    Returns
    -------
    tuple of sympy.Expr
        In theta_p, theta_p_dot, theta_p_ddot, x_wm_ddot, delta_dot and the constants.
    """
    th = N.theta
    position = sp.Matrix([N.x_wm + S.h_imu * sp.sin(th), S.h_imu * sp.cos(th)])
    accel = N.to_state(position.diff(S.t, 2))
    accel[0] += -S.h_imu * sp.sin(S.theta_p) * S.delta_dot**2  # centripetal of the yaw
    force = accel - sp.Matrix([N.G_X, N.G_Y])  # minus gravity (free-body frame)
    x_axis = sp.Matrix([sp.cos(S.theta_p), -sp.sin(S.theta_p)])
    z_axis = sp.Matrix([sp.sin(S.theta_p), sp.cos(S.theta_p)])
    return (sp.simplify(sp.expand(force.dot(x_axis))),
            sp.simplify(sp.expand(force.dot(z_axis))))


def imu_specific_force() -> tuple[sp.Expr, sp.Expr]:
    """(f_xi, f_zi): the specific force along the IMU's axes, the chassis's rotated by
    theta_offset about y (module docstring): x_i = cos(o) x - sin(o) z, z_i = sin(o) x +
    cos(o) z, so F . x_i = cos(o) f_x - sin(o) f_z and F . z_i = sin(o) f_x + cos(o) f_z.

    Returns
    -------
    tuple of sympy.Expr
        :func:`specific_force`'s, rotated (not re-simplified: at theta_offset = 0 the
        generated code then computes f_x and f_z as before, times 1, plus 0).
    """
    f_x, f_z = specific_force()
    c, s = sp.cos(S.theta_offset), sp.sin(S.theta_offset)
    return c * f_x - s * f_z, s * f_x + c * f_z


def encoder_angles() -> tuple[sp.Expr, sp.Expr]:
    """Each wheel's angle relative to the chassis, x_W / R - theta_p (Eqs 14-15, 21).

    Returns
    -------
    tuple of sympy.Expr
        (left, right) in x_wm, delta, theta_p, R and D.
    """
    return tuple(N.to_state(w) / S.R - S.theta_p for w in (N.WHEEL_L, N.WHEEL_R))


def sensors() -> SensorSet:
    f_x, f_z = imu_specific_force()
    enc_l, enc_r = encoder_angles()
    return SensorSet(
        channels=(
            Channel("gyro_pitch", "rad/s", S.theta_p_dot + b_gyro_pitch, "gyro",
                    "gyro about the chassis y axis (the axle, to the left): + when the top "
                    "pitches forward", ("gyro", "y")),
            Channel("gyro_yaw", "rad/s",
                    -S.delta_dot * sp.cos(S.theta_p + S.theta_offset) + b_gyro_yaw,
                    "gyro", "gyro about the chassis z axis (up the chassis): + turning left, "
                    "counter-clockwise seen from above (the paper's delta grows turning right)",
                    ("gyro", "z")),
            Channel("accel_x", "m/s^2", f_x, "accelerometer",
                    "specific force along the chassis x axis (forward): -g sin(theta_p) when "
                    "tilted forward at rest", ("accelerometer", "x")),
            Channel("accel_z", "m/s^2", f_z, "accelerometer",
                    "specific force along the chassis z axis (up the chassis): +g upright at "
                    "rest", ("accelerometer", "z")),
            Channel("encoder_left", "rad", enc_l, "encoder",
                    "left wheel's angle relative to the chassis: + rolling forward; counts "
                    "since the start", ("jointpos", "hinge_left")),
            Channel("encoder_right", "rad", enc_r, "encoder",
                    "right wheel's angle relative to the chassis: + rolling forward; counts "
                    "since the start", ("jointpos", "hinge_right")),
        ),
        biases=(Bias(b_gyro_pitch, "gyro_pitch", "offset of the pitch-rate gyro"),
                Bias(b_gyro_yaw, "gyro_yaw", "offset of the yaw-rate gyro")))
