"""The sensor sets the estimator can read, from ``generated/manifest.json`` (no SymPy).

A sensor set (``derivation/sensors/<name>.py``) is what the EKF measures every period: named
channels with units, and the generated EKF update that reads them. The paper's set is
``full_state`` (y = x, the six states in ``STATE_NAMES`` order).
"""

from __future__ import annotations

from dataclasses import dataclass

from sbr_codegen.runtime.manifest import MANIFEST


@dataclass(frozen=True)
class SensorSet:
    """One sensor set: its channels in measurement order, their units and the generated
    EKF update that takes them.

    Parameters
    ----------
    name : str
        The set's name (a file of ``derivation/sensors/``).
    channels : tuple of str
        What it measures, in measurement order.
    units : tuple of str
        The unit of each channel.
    update : str
        The generated EKF update, ``<prefix>_ekf_update``.
    """

    name: str
    channels: tuple[str, ...]
    units: tuple[str, ...]
    update: str


#: The sensor registry: every sensor set by name.
REGISTRY: dict[str, SensorSet] = {
    name: SensorSet(name, tuple(e["channels"]), tuple(e["units"]), e["update"])
    for name, e in sorted(MANIFEST.get("sensors", {}).items())}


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
