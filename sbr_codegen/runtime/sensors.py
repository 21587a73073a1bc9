"""The sensor sets the estimator can read, from ``generated/manifest.json`` (no SymPy).

A sensor set (``derivation/sensors/<name>.py``) is what the EKF measures every period: named
channels with units and kinds, optional bias states, and the generated functions that read
them. The paper's set is ``full_state`` (y = x, the six states in ``STATE_NAMES`` order,
read by the full-state ``ekf_update``); a robot's is ``imu_encoders`` (gyros,
accelerometer, wheel encoders: its own ``sense``, ``measure`` and ``ekf_update``).

A log of one run (issue 23's replay reads it) has the columns :func:`log_columns`: the
time, the two inputs, then the set's channels under their names, each in its raw unit
(:attr:`SensorSet.raw_units`: an encoder in whole counts).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sbr_codegen.runtime.manifest import INPUT_NAMES, MANIFEST


@dataclass(frozen=True)
class SensorSet:
    """One sensor set: its channels in measurement order and what reads them.

    Parameters
    ----------
    name : str
        The set's name (a file of ``derivation/sensors/``).
    channels : tuple of str
        What it measures, in measurement order.
    units : tuple of str
        The unit of each channel's h.
    kinds : tuple of str
        Each channel's kind: "state", "gyro", "accelerometer" or "encoder".
    meanings : tuple of str
        Each channel's axis and sign.
    elements : tuple
        Each channel's MuJoCo sensor element (type, axis or joint), or None.
    biases : tuple of str
        The bias states (appended to xa when the scenario estimates them).
    bias_channels : tuple of str
        The channel each bias offsets.
    full_state : bool
        Whether it is y = x (today's full-state loop).
    functions : dict of str to str
        The generated functions: ``update`` (full state), or ``sense``, ``measure``,
        ``ekf_update`` and, with biases, ``ekf_update_bias``, ``ekf_predict_bias``.
    """

    name: str
    channels: tuple[str, ...]
    units: tuple[str, ...]
    kinds: tuple[str, ...]
    meanings: tuple[str, ...]
    elements: tuple[tuple[str, str] | None, ...]
    biases: tuple[str, ...]
    bias_channels: tuple[str, ...]
    full_state: bool
    functions: dict[str, str] = field(default_factory=dict)

    @property
    def raw_units(self) -> tuple[str, ...]:
        """The unit of each channel as the sensor delivers it (an encoder: counts)."""
        return tuple("count" if k == "encoder" else u
                     for k, u in zip(self.kinds, self.units, strict=True))

    def short(self, key: str) -> str:
        """A generated function's name without the model prefix.

        Parameters
        ----------
        key : str
            A key of ``functions`` (``measure``, ``ekf_update``, ...).

        Returns
        -------
        str
            E.g. ``ekf_update_imu_encoders`` (an attribute of ``compiled.model("paper")``).
        """
        return self.functions[key].removeprefix(MANIFEST["models"]["paper"]["prefix"] + "_")


def _entry(name: str, e: dict) -> SensorSet:
    return SensorSet(name, tuple(e["channels"]), tuple(e["units"]), tuple(e["kinds"]),
                     tuple(e["meanings"]),
                     tuple(tuple(el) if el else None for el in e["elements"]),
                     tuple(b["name"] for b in e["biases"]),
                     tuple(b["channel"] for b in e["biases"]), bool(e["full_state"]),
                     dict(e["functions"]))


#: The sensor registry: every sensor set by name.
REGISTRY: dict[str, SensorSet] = {
    name: _entry(name, e) for name, e in sorted(MANIFEST.get("sensors", {}).items())}


def sensor_set(name: str) -> SensorSet:
    """The sensor set called ``name``.

    Parameters
    ----------
    name : str
        A name of :data:`REGISTRY`.

    Returns
    -------
    SensorSet
        Its entry (ValueError, one line naming the known ones, for another name).
    """
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown sensor set {name!r}; known: {', '.join(REGISTRY)}") from None


def log_columns(name: str) -> tuple[str, ...]:
    """The columns of a log of the set ``name``: ``t`` [s], the inputs [V], the channels.

    Parameters
    ----------
    name : str
        A sensor set.

    Returns
    -------
    tuple of str
        ``("t", "v_theta", "v_delta", <channel>...)``.
    """
    return ("t", *INPUT_NAMES, *sensor_set(name).channels)
