"""The MuJoCo model of the robot (MJCF), written from the parameter vector p.

Every number comes from p (``generated/manifest.json``'s PARAM_NAMES order: the one table
of ``derivation/symbols.py``, the rider included) and from the scenario's ``[mujoco]``
settings (``defaults.toml`` gives each one's reason); the text is deterministic (fixed
order, ``repr`` of each float), so the same p and settings give the same bytes.

Bodies (MuJoCo frame: x forward, y left, z up; the body frame's origin is the axle):

- ``body``: chassis and rider as one rigid body on a free joint. Mass M = M_V + M_R, COG
  at L = (M_V h/2 + M_R c_R L_r) / M up the body axis (Eq 27). Pitch inertia about that
  COG from the parts (the Lagrangian model's reading, ``derivation/lagrange.py``): the
  chassis J_v about its own COG at h/2 (Eq 25), the rider a uniform rod of length L_r,
  M_R L_r^2 / 12 about its COG at c_R L_r, each moved to L by the parallel-axis theorem.
  Roll inertia: ``roll_inertia_factor`` x the pitch one (the paper is planar: no roll).
  Yaw inertia: ``yaw_inertia_factor`` x the paper's J_delta = M D^2 / 12 (Eq 5).
  One body, not two: MuJoCo checks the triangle inequality per body, and a rider rod
  with L_r -> 0 but M_R > 0 would break it on its own.
- ``wheel_left`` / ``wheel_right``: uniform discs (M_W, R) on hinges about +y at y = +-D/2:
  spin inertia M_W R^2 / 2 (Eq 23), diametral M_W R^2 / 4 (a thin disc). Their geoms are
  the only ones that touch the floor (the fall criterion, abs(theta_p) >= pi/2, is the
  generated plants'; a chassis-floor contact would stop a fall earlier).
- Motors (Eqs 28-31, 43-47, L_i = 0): ``<general>`` actuators on the hinges, torque
  (K_m / r) v - (K_m K_e / r + K_f) omega with omega the hinge speed (the wheel relative
  to the chassis, what a chassis-mounted motor turns), v the wheel's voltage; the bias is
  declared ``biastype="affine"`` (MuJoCo's default "none" would drop it silently). A
  motor's dry friction (``[actuators] coulomb_torque``) is the hinge's ``frictionloss``,
  MuJoCo's own dry-friction constraint (it sticks below the torque).
- Sensors: a site ``imu`` on the body axis at h_imu above the axle (the IMU, axes the
  body's: x forward, y left, z up the chassis, pitched by theta_offset about y) and, when
  a run reads a sensor set, MuJoCo's own elements named after their type: ``gyro`` and
  ``accelerometer`` at the site,
  ``jointpos_hinge_left`` / ``_right`` (each wheel's angle relative to the chassis).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sbr_codegen.runtime.manifest import NOMINAL, PARAM_NAMES

#: Each run's mjData arena (contacts, constraints, solver stack). MuJoCo's default for
#: this model is 13 MB, which a sweep's batch of 256 runs would hold at once; a run here
#: uses at most 29 kB (measured, maxuse_arena: cylinder wheels, rolling contacts,
#: pyramidal cones, 5 V; 6 kB with the defaults), so 512 kB leaves a 17-fold margin.
ARENA = "512K"

#: [mujoco] contact -> MuJoCo's condim: the contact's constraint dimensions.
CONDIM = {"frictionless": 1, "frictional": 3, "torsional": 4, "rolling": 6}


class _Read(dict):
    """p by name, remembering which constants were read (what the MJCF expresses)."""

    def __init__(self, p: np.ndarray):
        super().__init__(zip(PARAM_NAMES, map(float, p), strict=True))
        self.read: set[str] = set()

    def __getitem__(self, name: str) -> float:
        self.read.add(name)
        return super().__getitem__(name)


def unexpressed(p: np.ndarray, settings: Any) -> list[str]:
    """The constants of p that the MJCF does not express and that differ from their nominal
    value (a constant added to the table is one until this writer reads it): the MuJoCo
    model would silently leave them out, so a scenario with them is refused.

    Parameters
    ----------
    p : numpy.ndarray
        The parameters.
    settings : Mujoco
        The scenario's ``[mujoco]`` settings.

    Returns
    -------
    list of str
        Their names (empty: the MJCF expresses every constant that is set).
    """
    v = _Read(p)
    _text(v, settings)
    return [n for i, n in enumerate(PARAM_NAMES)
            if n not in v.read and float(p[i]) != float(NOMINAL[i])]


def _f(v: float) -> str:
    return repr(float(v))


def _vec(*vs: float) -> str:
    return " ".join(_f(v) for v in vs)


def _gravity(v: _Read) -> str:
    """Gravity in the ground's frame (x along the travel, z the ground's normal): a slope
    alpha_slope tilts it, -g (sin alpha, 0, cos alpha), as in the free-body equations."""
    a, g = v["alpha_slope"], v["g"]
    return _vec(-g * np.sin(a), 0.0, -g * np.cos(a))


def _mounting(v: _Read) -> str:
    """The IMU site's orientation: its axes pitched by theta_offset about the body's y (the
    axle; MuJoCo's rotation about +y by +a tilts z towards +x, forward, the sense of
    theta_p), so MuJoCo's gyro and accelerometer read along the IMU's axes as the sensor
    set's h has them (derivation/sensors/imu_encoders.py); none at 0, the body's axes."""
    offset = v["theta_offset"]
    return f' euler="0 {_f(offset)} 0"' if offset != 0.0 else ""


def bodies(p: np.ndarray | _Read, settings: Any) -> dict[str, float]:
    """The rigid-body numbers of the model from p: masses, the COG height L, the body's
    inertias about its COG (roll, pitch, yaw) and the wheels' (diametral, spin).

    Parameters
    ----------
    p : numpy.ndarray
        The parameters (or the writer's record of them).
    settings : Mujoco
        The scenario's ``[mujoco]`` settings.

    Returns
    -------
    dict of str to float
        The numbers by name (SI units).
    """
    v = p if isinstance(p, _Read) else _Read(p)
    M_V, M_R, h, L_r, c_R = v["M_V"], v["M_R"], v["h"], v["L_r"], v["c_R"]
    M = M_V + M_R
    L = (M_V * h / 2 + M_R * c_R * L_r) / M  # Eq 27
    pitch = (v["J_v"] + M_V * (h / 2 - L) ** 2  # chassis about its COG (Eq 25), moved to L
             + M_R * L_r**2 / 12 + M_R * (c_R * L_r - L) ** 2)  # rider rod, moved to L
    yaw = settings.yaw_inertia_factor * M * v["D"] ** 2 / 12  # Eq 5
    M_W, R = v["M_W"], v["R"]
    return {"M": M, "L": L, "I_roll": settings.roll_inertia_factor * pitch, "I_pitch": pitch,
            "I_yaw": yaw, "M_W": M_W, "I_wheel_spin": M_W * R**2 / 2,  # Eq 23
            "I_wheel_diam": M_W * R**2 / 4}


#: The sensor elements a run that reads a sensor set gets (type, attribute, object).
SENSORS = (("gyro", "site", "imu"), ("accelerometer", "site", "imu"),
           ("jointpos", "joint", "hinge_left"), ("jointpos", "joint", "hinge_right"))


def sensor_name(kind: str, obj: str) -> str:
    """The name of a sensor element in the MJCF: its type, and its joint for a joint's.

    Parameters
    ----------
    kind : str
        The element's type (``gyro``, ``accelerometer``, ``jointpos``).
    obj : str
        Its site or joint.

    Returns
    -------
    str
        ``gyro``, ``accelerometer``, ``jointpos_hinge_left``, ...
    """
    return f"{kind}_{obj}" if kind == "jointpos" else kind


def mjcf(p: np.ndarray, settings: Any, sensors: bool = False, friction: float = 0.0) -> str:
    """The MJCF text of the robot.

    Parameters
    ----------
    p : numpy.ndarray
        The parameters.
    settings : Mujoco
        The scenario's ``[mujoco]`` settings.
    sensors : bool, optional
        Whether to write the sensor elements (:data:`SENSORS`).
    friction : float, optional
        Each motor's dry friction torque [N m] (the hinges' ``frictionloss``).

    Returns
    -------
    str
        The MJCF (ValueError naming any constant it cannot express, :func:`unexpressed`).
    """
    missing = unexpressed(p, settings)
    if missing:
        raise ValueError(f"the MuJoCo model does not express {', '.join(missing)}")
    return _text(_Read(p), settings, sensors, friction)


def _text(v: _Read, settings: Any, sensors: bool = False, friction: float = 0.0) -> str:
    b = bodies(v, settings)
    s = settings
    R, D = v["R"], v["D"]
    gain = v["K_m"] / v["r"]
    damping = v["K_m"] * v["K_e"] / v["r"] + v["K_f"]
    contact = (f'condim="{CONDIM[s.contact]}" friction="{_vec(*s.friction)}" '
               f'solref="{_vec(*s.solref)}" solimp="{_vec(*s.solimp)}"')
    wheel_size = _f(R) if s.wheel_geom == "sphere" else _vec(R, s.wheel_half_width)
    lines = [
        '<mujoco model="sbr">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_f(s.timestep)}" integrator="{s.integrator}" cone="{s.cone}" '
        f'impratio="{_f(s.impratio)}" noslip_iterations="{s.noslip_iterations}" '
        f'solver="{s.solver}" iterations="{s.iterations}" tolerance="{_f(s.tolerance)}" '
        f'gravity="{_gravity(v)}"/>',
        f'  <size memory="{ARENA}"/>',
        "  <worldbody>",
        f'    <geom name="floor" type="plane" size="0 0 1" contype="0" conaffinity="1" '
        f'{contact}/>',
        f'    <body name="body" pos="0 0 {_f(R)}">',
        '      <freejoint name="root"/>',
        f'      <inertial pos="0 0 {_f(b["L"])}" mass="{_f(b["M"])}" '
        f'diaginertia="{_vec(b["I_roll"], b["I_pitch"], b["I_yaw"])}"/>',
        f'      <geom name="chassis" type="capsule" fromto="0 0 0 0 0 {_f(v["h"])}" '
        'size="0.03" contype="0" conaffinity="0"/>',
        f'      <site name="imu" pos="0 0 {_f(v["h_imu"])}"{_mounting(v)}/>',
    ]
    if v["M_R"] > 0 and v["L_r"] > 0:
        lines.append(f'      <geom name="rider" type="capsule" fromto="0 0 0 0 0 '
                     f'{_f(v["L_r"])}" size="0.05" contype="0" conaffinity="0"/>')
    for side, y in (("left", D / 2), ("right", -D / 2)):
        lines += [
            f'      <body name="wheel_{side}" pos="0 {_f(y)} 0">',
            f'        <joint name="hinge_{side}" type="hinge" axis="0 1 0"'
            + (f' frictionloss="{_f(friction)}"' if friction > 0 else "") + "/>",
            f'        <inertial pos="0 0 0" mass="{_f(b["M_W"])}" '
            f'diaginertia="{_vec(b["I_wheel_diam"], b["I_wheel_spin"], b["I_wheel_diam"])}"/>',
            f'        <geom name="wheel_{side}" type="{s.wheel_geom}" size="{wheel_size}" '
            + ('zaxis="0 1 0" ' if s.wheel_geom == "cylinder" else "")
            + f'contype="1" conaffinity="0" {contact}/>',
            "      </body>",
        ]
    lines += ["    </body>", "  </worldbody>", "  <actuator>"]
    for side in ("left", "right"):
        lines.append(f'    <general name="motor_{side}" joint="hinge_{side}" '
                     f'gainprm="{_f(gain)}" biastype="affine" biasprm="0 0 {_f(-damping)}"/>')
    lines.append("  </actuator>")
    if sensors:
        lines += ["  <sensor>", *(f'    <{kind} name="{sensor_name(kind, obj)}" {attr}="{obj}"/>'
                                  for kind, attr, obj in SENSORS), "  </sensor>"]
    lines += ["</mujoco>", ""]
    return "\n".join(lines)
