"""What ``generated/manifest.json`` declares: names, orders, nominal values, models.

Reading it loads no compiled code (and no SymPy), so the scenario loader and the CLI's
argument checks can use the names before anything is built.
"""

from __future__ import annotations

import json

import numpy as np

from sbr_codegen.runtime.build import generated_dir

MANIFEST: dict = json.loads((generated_dir() / "manifest.json").read_text(encoding="utf-8"))
STATE_NAMES: tuple[str, ...] = tuple(MANIFEST["state_names"])
INPUT_NAMES: tuple[str, ...] = tuple(MANIFEST["input_names"])
DISTURBANCE_NAMES: tuple[str, ...] = tuple(MANIFEST["disturbance_names"])
PARAM_NAMES: tuple[str, ...] = tuple(MANIFEST["param_names"])
ESTIMATED_NAMES: tuple[str, ...] = tuple(MANIFEST["estimated_names"])
REFERENCE_NAMES: tuple[str, ...] = tuple(MANIFEST["reference_names"])
GAIN_NAMES: tuple[str, ...] = tuple(MANIFEST["gain_names"])
MODELS: tuple[str, ...] = tuple(MANIFEST["model_names"])  # the paper's first
#: The paper's model's functions (the controllers', the EKF's): name -> args, outs. Every
#: model lists its own under ``MANIFEST["models"][name]["signatures"]`` (a variant with more
#: states has its plant functions at its own size).
SIGNATURES: dict = MANIFEST["models"][MODELS[0]]["signatures"]
PARAM_UNITS: tuple[str, ...] = tuple(MANIFEST["units"])
#: Per parameter, "positive" or "nonnegative" (the symbol's assumption in the table).
PARAM_SIGNS: tuple[str, ...] = tuple(MANIFEST["param_signs"])
NOMINAL: np.ndarray = np.array(MANIFEST["nominal"], dtype=float)
NOMINAL.setflags(write=False)
#: Where the EKF's estimated parameters (M_R, L_r) sit in p.
ESTIMATED_INDEX: tuple[int, ...] = tuple(PARAM_NAMES.index(n) for n in ESTIMATED_NAMES)
#: The paper's model's dimensions (those of the controllers and the EKF): states, inputs,
#: disturbances, parameters, reference; the EKF's state x + (M_R, L_r), whose estimates
#: sit at XA_ESTIMATED (a variant's own state size is ``compiled.model(name).nx``).
NX, NU, ND, NP, NREF = (len(v) for v in (STATE_NAMES, INPUT_NAMES, DISTURBANCE_NAMES,
                                         PARAM_NAMES, REFERENCE_NAMES))
NXA = NX + len(ESTIMATED_NAMES)
XA_ESTIMATED = slice(NX, NXA)


def params(**overrides: float) -> np.ndarray:
    """The parameter vector in PARAM_NAMES order: nominal values with ``overrides``.

    Parameters
    ----------
    **overrides : float
        Values by parameter name, e.g. ``M_R=200.0, L_r=3.0`` (ValueError naming the
        known ones for an unknown name).

    Returns
    -------
    numpy.ndarray, shape (NP,)
        A fresh vector, one entry per constant of the table.
    """
    p = NOMINAL.copy()
    for name, value in overrides.items():
        if name not in PARAM_NAMES:
            raise ValueError(f"unknown parameter {name!r}; known: {', '.join(PARAM_NAMES)}")
        p[PARAM_NAMES.index(name)] = float(value)
    return p
