"""The exact lines the scenario loader refuses with where the value shown matters: a
command-line setting (``check_setting``: no file to name), the controller list, a
[gains] entry that is not a table, gains missing from a table, ``with_gains``, and the
64-bit range of TOML's integers."""

import pytest

from sbr_codegen.runtime.scenario import ScenarioError, check_setting, load, load_case
from tests.test_scenario_rules import BASE

RIDER = "[rider]\nM_R = 100.0\nL_r = 2.0\n"


def _refusal(tmp_path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load(path)
    return str(err.value)


def test_a_command_line_setting_is_converted_and_refused_without_a_file_name():
    """The CLI's options go through check_setting; argparse puts the option in front."""
    value = check_setting("simulation", "duration", 2)
    assert type(value) is float and value == 2.0
    with pytest.raises(ScenarioError) as err:
        check_setting("simulation", "Ts", -1.0)
    assert str(err.value) == "simulation.Ts = -1.0 is not allowed; expected a sampling time > 0 s"
    with pytest.raises(ScenarioError) as err:
        check_setting("simulation", "Tz", 1.0)
    assert str(err.value).startswith("unknown key simulation.Tz; known keys: Ts, substeps, ")


def test_a_bad_controller_list_is_shown_as_given(tmp_path):
    assert _refusal(tmp_path, BASE + '[simulation]\ncontrollers = ["SMC", "PD"]\n') == (
        "bad.toml: simulation.controllers = ['SMC', 'PD'] is not allowed; expected a list of "
        "distinct controllers out of ESMC, SMC, LQR, ELQR")


def test_a_gains_entry_that_is_not_a_table_names_the_gains_it_needs(tmp_path):
    assert _refusal(tmp_path, RIDER + "[gains]\nSMC = 3\n") == (
        "bad.toml: gains.SMC = 3 is not allowed; expected a table of the gains K_theta, "
        "a_theta, K_delta, a_delta ([gains.SMC])")


def test_every_missing_gain_is_named(tmp_path):
    text = BASE.rsplit("K_delta", 1)[0]  # [gains.SMC] without K_delta and a_delta
    assert _refusal(tmp_path, text) == "bad.toml: gains.SMC lacks K_delta, a_delta"


def test_with_gains_refusal_names_the_file_and_the_gains():
    with pytest.raises(ScenarioError) as err:
        load_case(1).with_gains("SMC", [1.0, 0.0, 1.0, 1.0])
    assert str(err.value) == ("case1.toml: gains.SMC = [1.0, 0.0, 1.0, 1.0] is not allowed; "
                              "expected 4 numbers > 0")


# TOML integers are signed 64-bit (tomllib reads any size): the largest one, 2**63 - 1,
# is a valid seed; one more is refused even where the key's own rule has no upper bound.
@pytest.mark.parametrize("section,key,allowed", [
    ("realism", "seed", "an integer >= 0"),
    ("limits", "max_substeps_per_run", "an integer >= 1"),
])
def test_integers_are_64_bit(tmp_path, section, key, allowed):
    ok = tmp_path / "ok.toml"
    ok.write_text(BASE + f"[{section}]\n{key} = {2**63 - 1}\n")
    assert getattr(getattr(load(ok), section), key) == 2**63 - 1
    assert _refusal(tmp_path, BASE + f"[{section}]\n{key} = {2**63}\n") == (
        f"bad.toml: {section}.{key} = {2**63} is not allowed; expected {allowed}")
