"""Where a scenario comes from: a path given as text, a file inside a zip archive (the
Traversable that ``importlib.resources`` gives for a zipped package), and an overlay of
defaults.toml (``--defaults FILE``); every refusal names the file it is about by its name."""

import zipfile

import numpy as np
import pytest

from sbr_codegen.runtime.scenario import ScenarioError, load, load_case, read_defaults
from tests.test_scenario_rules import BASE


def _file(tmp_path, text: str, name: str):
    path = tmp_path / name
    path.write_text(text)
    return path


def _refusal(call, *args) -> str:
    with pytest.raises(ScenarioError) as err:
        call(*args)
    return str(err.value)


def test_a_path_given_as_text_loads_and_is_named_by_its_file_name(tmp_path):
    sc = load(str(_file(tmp_path, BASE, "my_rider.toml")))
    assert (sc.name, sc.file, sc.rider.M_R) == ("my_rider", "my_rider.toml", 100.0)
    bad = _file(tmp_path, BASE.replace("M_R = 100.0", "M_R = -1.0"), "bad.toml")
    assert _refusal(load, str(bad)).startswith("bad.toml: rider.M_R = -1.0 is not allowed")


def test_a_scenario_inside_a_zip_archive_loads(tmp_path):
    archive = tmp_path / "scenarios.zip"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("rider.toml", BASE.replace("M_R = 100.0", "M_R = 120.0"))
    sc = load(zipfile.Path(archive, "rider.toml"))
    assert (sc.name, sc.rider.M_R) == ("rider", 120.0)


OVERLAY = "[simulation]\nTs = 0.002\n[reference]\ndelta_amplitude = 0.04\n"


def test_an_overlay_changes_its_keys_and_keeps_the_rest(tmp_path):
    overlay = _file(tmp_path, OVERLAY, "over.toml")
    defaults, over = read_defaults(), read_defaults(overlay)
    assert (over["simulation"]["Ts"], over["reference"]["delta_amplitude"]) == (0.002, 0.04)
    over["simulation"]["Ts"], over["reference"]["delta_amplitude"] = 0.001, 0.1
    for section, table in defaults.items():  # nothing else changed
        assert over[section].keys() == table.keys(), section
        assert all(np.array_equal(over[section][k], v) for k, v in table.items()), section
    for sc in (load(_file(tmp_path, BASE, "s.toml"), overlay), load_case(2, overlay)):
        assert (sc.simulation.Ts, sc.reference.delta_amplitude) == (0.002, 0.04)


def test_an_overlay_may_set_only_the_sections_of_the_defaults(tmp_path):
    overlay = _file(tmp_path, OVERLAY + "[rider]\nM_R = 1.0\n", "over.toml")
    sections = ", ".join(read_defaults())
    assert sections == ("robot, simulation, initial, reference, ekf, realism, sensors, actuators, "
                        "lqr, limits, mujoco, inductance")
    assert _refusal(read_defaults, overlay) == (
        f"over.toml: [rider] is not a section of defaults.toml; an overlay may set {sections}")


def test_a_bad_overlay_value_names_the_overlay_not_the_case(tmp_path):
    overlay = _file(tmp_path, "[simulation]\nTs = -1.0\n", "over.toml")
    assert _refusal(load_case, 1, overlay) == (
        "over.toml: simulation.Ts = -1.0 is not allowed; expected a sampling time > 0 s")
    consistent = _file(tmp_path, "[simulation]\nTs = 100.0\n", "slow.toml")
    assert _refusal(load_case, 1, consistent).startswith(  # checked with the case's keys
        "case1.toml: simulation.duration = 60 s is not allowed with Ts = 100 s")

