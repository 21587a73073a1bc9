"""The selectable controllers, read off the manifest by the rule of ``runtime/controllers.py``:
each generated law runs as its name in capitals with the nominal rider, and also as ``E`` +
name with the EKF's estimate when its voltages depend on the rider or its gains are
designed; the SMC law (the paper's ESMC, SMC) comes first, the others in name order."""

import json
from pathlib import Path

import pytest

from sbr_codegen.runtime import controllers

MANIFEST = json.loads((Path(__file__).parents[1] / "generated" / "manifest.json").read_text())


def _law(function: str, uses_rider: bool, design: str) -> dict:
    return {"function": function, "gains": [f"k_{function}"], "diagnostics": ["e"],
            "design": design, "uses_rider": uses_rider}


def test_every_controller_is_its_generated_law():
    laws = MANIFEST["controllers"]
    assert list(controllers.REGISTRY) == ["ESMC", "SMC", "LQR", "ELQR"]
    for name, c in controllers.REGISTRY.items():
        law = laws[name.removeprefix("E").lower()]
        assert (c.name, c.law, c.function) == (name, name.removeprefix("E").lower(),
                                               law["function"])
        assert (c.gain_names, c.diagnostics) == (tuple(law["gains"]), tuple(law["diagnostics"]))
        assert c.design == law["design"] and c.estimated == name.startswith("E")
        assert c.designed == (law["design"] != "set")


def test_only_a_law_the_estimate_can_change_gets_an_estimated_twin(monkeypatch):
    monkeypatch.setattr(controllers, "MANIFEST", {"controllers": {
        "pd": _law("f_pd", False, "set"),        # neither: the estimate changes nothing
        "smc": _law("f_smc", True, "set"),       # the voltages use the rider
        "mpc": _law("f_mpc", False, "mpc"),      # designed gains
        "lqr": _law("f_lqr", True, "lqr")}})
    known = controllers._known()
    assert list(known) == ["ESMC", "SMC", "LQR", "ELQR", "MPC", "EMPC", "PD"]
    assert [known[n].function for n in ("ESMC", "EMPC", "PD")] == ["f_smc", "f_mpc", "f_pd"]
    assert known["EMPC"].designed and not known["PD"].designed
    assert [n for n, c in known.items() if c.estimated is True] == ["ESMC", "ELQR", "EMPC"]
    assert all(c.estimated is False for n, c in known.items() if not n.startswith("E"))
    assert known["MPC"].diagnostics == ("e",)
    monkeypatch.setattr(controllers, "MANIFEST", {"controllers": {  # an SMC blind to the rider
        "smc": _law("f_smc", False, "set"), "lqr": _law("f_lqr", False, "lqr")}})
    assert list(controllers._known()) == ["SMC", "LQR", "ELQR"]
    monkeypatch.setattr(controllers, "MANIFEST", {})  # a manifest without controllers
    assert controllers._known() == {}


@pytest.mark.parametrize("name", ["PID", "esmc", ""])
def test_an_unknown_controller_is_refused_naming_the_known_ones(name):
    with pytest.raises(ValueError) as err:
        controllers.controller(name)
    assert str(err.value) == f"unknown controller {name!r}; known: ESMC, SMC, LQR, ELQR"
    assert err.value.__cause__ is None and err.value.__suppress_context__


def test_a_known_controller_is_found_by_name():
    assert controllers.controller("ELQR") is controllers.REGISTRY["ELQR"]
