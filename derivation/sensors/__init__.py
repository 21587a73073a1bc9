"""Sensor sets as SymPy expressions: one file per set, each defining ``sensors() -> SensorSet``.

A sensor set is what the estimator measures: named channels, each with its unit and its
measurement expression in the symbols of ``derivation/symbols.py`` -- the state ``STATE``,
the accelerations (``theta_p_ddot``, ``x_wm_ddot``, ``delta_ddot``: an accelerometer reads
them), the input ``INPUT``, the parameters ``PARAMS`` (the rider ``ESTIMATED`` among them)
-- and the set's own bias states (a gyro's offset, estimated beside the rider when the
scenario asks for it). ``make regenerate`` emits, for every set but the paper's
``full_state``:

- ``<prefix>_sense_<set>(x, u, p, x_dot) -> z``: the channels from the state and its
  derivative, the biases zero (what an ideal sensor on any plant reads: the rollout feeds
  it the plant's own accelerations);
- ``<prefix>_measure_<set>(xa, u, p) -> z``: the EKF's model z = h(xa, u, p), the
  accelerations of Eqs 52, 53, 58 at the input u and the estimated rider (d = 0);
- ``<prefix>_ekf_update_<set>(xa_pred, P_pred, z, r_meas, valid, u, p)``: the Joseph-form
  update channel by channel (diagonal R) with the Jacobian of h by AD, skipping every
  channel whose ``valid`` entry is 0 (a dropped sample); with bias states also
  ``..._ekf_update_<set>_bias`` and ``..._ekf_predict_<set>_bias`` on the longer xa.

Each set is recorded in ``generated/manifest.json`` (channels, units, kinds, biases, the
generated functions) and the runtime's registry (:mod:`sbr_codegen.runtime.sensors`) is
read off that. The paper's set is ``full_state`` (y = x: every state measured, read by the
full-state ``ekf_update`` / ``ekf_update_diagonal``); a robot's is ``imu_encoders``.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

import sympy as sp

from sbr_codegen.derivation import symbols as S

#: The kinds of channel: what the scenario's [sensors] settings do to a reading
#: (runtime/sensing.py). "state": a state read exactly (full_state, noise from [realism]);
#: "gyro": white noise and a bias; "accelerometer": white noise; "encoder": an incremental
#: encoder, zero at the start, quantized to whole counts.
KINDS = ("state", "gyro", "accelerometer", "encoder")
#: The accelerations a channel may read (Eqs 52, 53, 58 substitute them in the EKF's h).
ACCELERATIONS = (S.theta_p_ddot, S.x_wm_ddot, S.delta_ddot)


@dataclass(frozen=True)
class Channel:
    """One measured channel.

    Parameters
    ----------
    name : str
        Its name (a column of a log, an entry of the firmware's raw vector).
    unit : str
        The unit of ``h``.
    h : sympy.Expr
        The reading in the state, the accelerations, the input, the parameters and the
        set's bias symbols.
    kind : str, optional
        One of :data:`KINDS`.
    meaning : str, optional
        The axis and sign, as the firmware's header documents it.
    element : tuple of str, optional
        The MuJoCo sensor element that reads it (type, axis or joint): the independent path
        the twin measures it by (``("gyro", "y")``, ``("jointpos", "hinge_left")``).
    """

    name: str
    unit: str
    h: sp.Expr
    kind: str = "state"
    meaning: str = ""
    element: tuple[str, str] | None = None


@dataclass(frozen=True)
class Bias:
    """A bias state of a sensor set: an offset added to one channel, a random walk.

    Parameters
    ----------
    symbol : sympy.Symbol
        The bias as it appears in the channel's h.
    channel : str
        The channel it offsets (its unit is the channel's).
    meaning : str
        What it is.
    """

    symbol: sp.Symbol
    channel: str
    meaning: str


@dataclass(frozen=True)
class SensorSet:
    """A set of channels, measured together every controller period, and its bias states."""

    channels: tuple[Channel, ...]
    biases: tuple[Bias, ...] = ()

    def __post_init__(self):
        names = [c.name for c in self.channels]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"a sensor set needs distinct channel names, got {names}")
        own = {b.symbol for b in self.biases}
        known = (set(S.STATE) | set(ACCELERATIONS) | set(S.INPUT) | set(S.PARAMS) | own)
        for c in self.channels:
            if c.kind not in KINDS:
                raise ValueError(f"channel {c.name}: kind {c.kind!r} is not one of "
                                 f"{', '.join(KINDS)}")
            extra = sorted(s.name for s in c.h.free_symbols - known)
            if extra:
                raise ValueError(f"channel {c.name}: h uses {', '.join(extra)}, outside the "
                                 "state, its accelerations, the input, the parameters and "
                                 "the set's biases")
        for b in self.biases:
            if b.channel not in names:
                raise ValueError(f"bias {b.symbol}: no channel {b.channel!r}")

    @property
    def selected_states(self) -> tuple[int, ...] | None:
        """The state indices the channels read when each channel is one state (a selection
        H of the identity's rows: the EKF's cheap case), else None."""
        rows = [S.STATE.index(c.h) if c.h in S.STATE else None for c in self.channels]
        return None if None in rows else tuple(rows)

    @property
    def is_full_state(self) -> bool:
        """Whether the set reads every state in STATE order and nothing else (y = x: the
        full-state EKF update reads it)."""
        return self.selected_states == tuple(range(len(S.STATE))) and not self.biases

    @property
    def bias_symbols(self) -> tuple[sp.Symbol, ...]:
        """The bias states, in declaration order (appended to the EKF's xa)."""
        return tuple(b.symbol for b in self.biases)

    def measurement(self, accelerations: dict[sp.Symbol, sp.Expr]) -> list[sp.Expr]:
        """h with the accelerations replaced (by a model's Eqs 52, 53, 58, or anything).

        Parameters
        ----------
        accelerations : dict of sympy.Symbol to sympy.Expr
            theta_p_ddot, x_wm_ddot, delta_ddot -> their expressions.

        Returns
        -------
        list of sympy.Expr
            Every channel's h, in channel order.
        """
        return [c.h.xreplace(accelerations) for c in self.channels]


def names() -> list[str]:
    """The sensor-set modules of this package, sorted (the file names without .py)."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def sets() -> dict[str, SensorSet]:
    """Every sensor set of this package by name (each module's ``sensors()``)."""
    return {n: importlib.import_module(f"{__name__}.{n}").sensors() for n in names()}
