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
    EKF update (``<prefix>_ekf_update``) that takes them."""

    name: str
    channels: tuple[str, ...]
    units: tuple[str, ...]
    update: str


#: The sensor registry: every sensor set by name.
REGISTRY: dict[str, SensorSet] = {
    name: SensorSet(name, tuple(e["channels"]), tuple(e["units"]), e["update"])
    for name, e in sorted(MANIFEST.get("sensors", {}).items())}


def sensor_set(name: str) -> SensorSet:
    """The sensor set called ``name``; ValueError (one line) naming the known ones."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown sensor set {name!r}; known: {', '.join(REGISTRY)}") from None
