"""The controllers a scenario can run, read off ``generated/manifest.json`` (no SymPy).

Each control law of ``derivation/controllers/`` (generated as ``<prefix>_<law>``) runs as
the controller named by the law in capitals with the nominal rider in p_hat (``SMC``,
``LQR``, ``PD``), and -- when its voltages depend on the rider or its gains are designed --
also with the EKF's estimate (``E`` + name: ``ESMC`` feeds the estimate to the SMC law,
``ELQR`` re-designs the LQR gain for it through the gain table of
:mod:`sbr_codegen.runtime.lqr`). The paper's ESMC and SMC come first.
"""

from __future__ import annotations

from dataclasses import dataclass

from sbr_codegen.runtime.manifest import MANIFEST


@dataclass(frozen=True)
class Controller:
    """One selectable controller: a generated law, and whether it uses the EKF.

    Parameters
    ----------
    name : str
        The controller's name (``SMC``, ``ESMC``, ``LQR``, ...).
    law : str
        The control law (a file of ``derivation/controllers/``).
    function : str
        The generated C function, ``<prefix>_<law>``.
    gain_names : tuple of str
        The law's gains, in the order the function takes them.
    diagnostics : tuple of str
        The two diagnostics the law returns (SMC: its sliding surfaces).
    design : str
        "set": gains from the scenario's ``[gains.<name>]``; "lqr": designed.
    estimated : bool
        Whether p_hat's rider (and a designed gain) comes from the EKF's estimate.
    """

    name: str
    law: str
    function: str
    gain_names: tuple[str, ...]
    diagnostics: tuple[str, ...]
    design: str
    estimated: bool

    @property
    def designed(self) -> bool:
        """Whether the gains are designed (LQR) rather than set in the scenario."""
        return self.design != "set"


def _known() -> dict[str, Controller]:
    laws = MANIFEST.get("controllers", {})
    out: dict[str, Controller] = {}
    for law in sorted(laws, key=lambda n: (n != "smc", n)):
        info = laws[law]
        variants = (True, False) if law == "smc" else (False, True)
        for estimated in variants:
            if estimated and not (info["uses_rider"] or info["design"] != "set"):
                continue  # the estimate would change nothing
            name = ("E" if estimated else "") + law.upper()
            out[name] = Controller(name, law, info["function"], tuple(info["gains"]),
                                   tuple(info["diagnostics"]), info["design"], estimated)
    return out


#: The controller registry: every selectable controller by name, the SMC law's first
#: (ESMC, SMC, LQR, ELQR, ...).
REGISTRY: dict[str, Controller] = _known()


def controller(name: str) -> Controller:
    """The controller called ``name``.

    Parameters
    ----------
    name : str
        A name of :data:`REGISTRY`.

    Returns
    -------
    Controller
        Its entry (ValueError, one line naming the known ones, for another name).
    """
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(REGISTRY)}") from None

