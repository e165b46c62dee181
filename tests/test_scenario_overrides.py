"""What a scenario takes from where: ``--set robot.model=FILE`` clears the named model's
options, and a message names the ``--set`` or file that caused it (issue 29, item 10)."""

import pytest
import yaml
from example_modules import example
from test_own_ch_arm import ARM, SIX_JOINTS

from vservo.diagrams.scenario import SCENARIOS_DIR, ScenarioError, load_scenario

ARM3 = example("three_joint_arm")

OWN = [o for o in ARM if not o.startswith(("robot.preset=", "kinematic_error."))]
"""The settings that put ``puma-hybrid`` on the test's 6-joint arm, without those of the
PUMA (its preset, encoder counts and DH errors)."""


@pytest.fixture
def arm6(tmp_path):
    urdf = tmp_path / "arm6.urdf"
    urdf.write_text(SIX_JOINTS)
    return urdf


def test_a_robot_file_by_set_clears_the_named_models_options(arm6):
    """Three runs (and a robot.preset= the README never mentioned) found them before."""
    scenario = load_scenario("puma-hybrid", [f"robot.model={arm6}", *OWN])
    error = scenario.kinematic_error
    assert (scenario.robot.preset, error.encoder_count_scale, error.dh_length_sd_m,
            error.dh_angle_sd_deg) == ("", 0.0, 0.0, 0.0)
    assert load_scenario("puma-hybrid").kinematic_error.encoder_count_scale == 1.0


def test_the_named_models_options_given_by_set_are_refused_at_once_naming_the_set(arm6):
    with pytest.raises(ScenarioError) as error:
        load_scenario("puma-hybrid", [f"robot.model={arm6}", *OWN, "robot.preset=toolbox",
                                      "kinematic_error.encoder_count_scale=1",
                                      "kinematic_error.dh_length_sd_m=0.001"])
    assert str(error.value).startswith(
        "--set kinematic_error.dh_length_sd_m=0.001: robot.preset, "
        "kinematic_error.encoder_count_scale, kinematic_error.dh_length_sd_m: are options of "
        f"another model than robot.model '{arm6}': robot.preset (its parameter set: a file's "
        "numbers are its own); kinematic_error.encoder_count_scale (the PUMA 560's encoder "
        "counts); kinematic_error.dh_length_sd_m (errors of the PUMA 560's DH table). Leave "
        "them out"), str(error.value)


def test_the_named_models_options_in_a_file_are_refused_at_once_naming_the_file(
        tmp_path, arm6):
    data = yaml.safe_load((SCENARIOS_DIR / "puma-hybrid.yaml").read_text())
    data["robot"]["model"] = str(arm6)
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError) as error:
        load_scenario(str(path), OWN)
    message = str(error.value)
    assert message.startswith(f"{path}: robot.preset, kinematic_error.encoder_count_scale, "
                              "kinematic_error.dh_length_sd_m, "
                              "kinematic_error.dh_angle_sd_deg: are options of"), message


def test_a_value_per_joint_that_a_robot_file_makes_wrong_blames_the_set_of_the_file(
        tmp_path):
    """kelly-static's q(0) has two values, the three-joint arm has three joints: the
    --set that gave the arm caused it (the message blamed the built-in file)."""
    urdf = tmp_path / "arm3.urdf"
    urdf.write_text(ARM3.URDF)
    with pytest.raises(ScenarioError) as error:
        load_scenario("kelly-static", [f"robot.model={urdf}", "robot.marker_frame=tool",
                                       "robot.preset="])
    assert str(error.value).startswith("--set robot.model=/"), str(error.value)
    assert str(error.value).endswith(": robot.q0_deg: needs 3 values, got 2")
