"""The Python API refuses what the command refuses, with the command's messages (issue 21,
item 8): every public function of ``vservo`` given a wrong or non-finite argument."""

import math
from pathlib import Path

import numpy as np
import pytest

import vservo
from vservo.diagrams.scenario import ScenarioError
from vservo.systems.camera import CameraConfig
from vservo.systems.ch_projection import CHParameters, ch_parameters_from_camera, ch_project

CAMERA = ch_parameters_from_camera(CameraConfig(position=[0, 0, 2], look_at=[0, 0, 0]))


@pytest.fixture(scope="module")
def kelly():
    return vservo.load_scenario("kelly-circle")


# ---------------------------------------------------------------------- open_loop_point


@pytest.mark.parametrize("I, J, d, needle", [
    (math.nan, 200.0, 1.5, "I_m = nan px must be a finite number"),
    (300.0, math.inf, 1.5, "J_m = inf px must be a finite number"),
    (300.0, 200.0, math.inf, "the distance d_I = inf m must be positive and finite"),
    (300.0, 200.0, math.nan, "the distance d_I = nan m must be positive and finite"),
    (300.0, 200.0, -1.0, "the distance d_I = -1 m must be positive and finite"),
    ("300", 200.0, 1.5, "I_m = '300' must be a number"),
    (300.0, None, 1.5, "J_m = None must be a number"),
])
def test_open_loop_point_refuses_what_is_not_a_pixel_or_a_distance(I, J, d, needle):
    with pytest.raises(ValueError) as info:
        vservo.open_loop_point(I, J, d, CAMERA)
    assert str(info.value).startswith(needle), str(info.value)


@pytest.mark.parametrize("field, value, needle", [
    ("H", [math.nan, 0.0, 0.0], "the camera's H has non-finite values"),
    ("C_a", math.inf, "the camera's C_a has non-finite values"),
    ("a", [0.0, 0.0, 0.0], "the camera is degenerate: H, V and a are linearly dependent"),
])
def test_open_loop_point_refuses_a_camera_that_is_none(field, value, needle):
    import dataclasses as dc
    camera = dc.replace(CAMERA, **{field: np.array(value) if isinstance(value, list)
                                   else value})
    with pytest.raises(ValueError, match=f"^{needle}"):
        vservo.open_loop_point(300.0, 200.0, 1.5, camera)
    with pytest.raises(ValueError, match="must be CHParameters"):
        vservo.open_loop_point(300.0, 200.0, 1.5, {"H": CAMERA.H})


def test_open_loop_point_of_a_good_pixel_is_on_its_ray():
    P = vservo.open_loop_point(300, 200.0, 1.5, CAMERA)
    np.testing.assert_allclose(ch_project(P, CAMERA), [300.0, 200.0], atol=1e-9)
    assert isinstance(CAMERA, CHParameters)


# ------------------------------------------------------------------------------ replace


def test_replace_takes_list_items_as_set_does(kelly):
    changed = vservo.replace(kelly, {"controller.K[0]": 100})
    assert changed.controller.K == [100.0, kelly.controller.K[1]]
    assert isinstance(changed.controller.K[0], float)
    assert changed.controller.K == vservo.load_scenario(
        "kelly-circle", ["controller.K[0]=100"]).controller.K
    assert kelly.controller.K[0] != 100.0  # the original is not changed


def test_replace_takes_numpy_values_and_whole_sections(kelly):
    camera = CameraConfig(**{**vars(kelly.camera), "fx": 900.0})
    changed = vservo.replace(kelly, {"controller.K": np.array([90.0, 80.0]),
                                     "timing.T_v": np.float64(0.02), "camera": camera})
    assert changed.controller.K == [90.0, 80.0] and changed.timing.T_v == 0.02
    assert changed.camera.fx == 900.0


@pytest.mark.parametrize("changes, set_text", [
    ({"controller.Kx": 1}, "controller.Kx=1"),
    ({"controller.K[5]": 1}, "controller.K[5]=1"),
    ({"controller.K[0]": -1}, "controller.K[0]=-1"),
    ({"camera.cx": math.nan}, "camera.cx=.nan"),
    ({"target.radius_px": -2000}, "target.radius_px=-2000"),
    ({"controller.K": 5}, "controller.K=5"),
    ({"timing.T_v": "abc"}, "timing.T_v=abc"),
    ({"target.kind": "expression", "target.u": "min(t)", "target.v": "t"}, None),
])
def test_replace_refuses_with_the_message_of_set(kelly, changes, set_text):
    with pytest.raises(ScenarioError) as api:
        vservo.replace(kelly, changes)
    api_message = str(api.value)
    assert api_message.startswith("scenario 'kelly-circle': "), api_message
    if set_text is None:
        set_text = [f"{k}={v}" for k, v in changes.items()]
    texts = [set_text] if isinstance(set_text, str) else set_text
    with pytest.raises(ScenarioError) as command:
        vservo.load_scenario("kelly-circle", texts)
    problem = str(command.value).partition(": ")[2]
    assert api_message.partition(": ")[2] == problem


@pytest.mark.parametrize("scenario, changes, needle", [
    ("kelly-circle", {"timing.T_v": 0.02},
     "replace: expected a scenario (load_scenario gives one), got 'kelly-circle'"),
    (None, {"timing.T_v": 0.02}, "replace: expected a scenario (load_scenario gives one), "
                                 "got None"),
    ("KELLY", ["timing.T_v=0.02"], "replace: changes must be a mapping of dotted keys to "
                                   "values, got ['timing.T_v=0.02']"),
    ("KELLY", {3: 1}, "replace: changes must be a mapping of dotted keys to values, got key 3"),
])
def test_replace_of_what_is_not_a_scenario_is_one_line(kelly, scenario, changes, needle):
    with pytest.raises(ScenarioError) as info:
        vservo.replace(kelly if scenario == "KELLY" else scenario, changes)
    assert str(info.value) == needle


# ---------------------------------------------------------- load, check, explain, list


@pytest.mark.parametrize("call, needle", [
    (lambda: vservo.load_scenario("kelly-circle", "timing.T_v=0.02"),
     "overrides must be a list of 'key=value' texts, got the text 'timing.T_v=0.02'"),
    (lambda: vservo.load_scenario("kelly-circle", [("timing.T_v", 0.02)]),
     "overrides must be a list of 'key=value' texts, got ('timing.T_v', 0.02)"),
    (lambda: vservo.load_scenario(3), "a scenario is a built-in name or a path to a YAML file, "
                                      "got 3"),
    (lambda: vservo.load_scenario(Path("nowhere")), "unknown scenario 'nowhere'"),
    (lambda: vservo.check_scenario("kelly-circle"),
     "check_scenario: expected a scenario (load_scenario gives one), got 'kelly-circle'"),
    (lambda: vservo.explain_scenario("kelly-circle"),
     "explain_scenario: expected a scenario (load_scenario gives one), got 'kelly-circle'"),
])
def test_public_functions_refuse_wrong_arguments_in_one_line(call, needle):
    with pytest.raises(ScenarioError) as info:
        call()
    assert str(info.value).startswith(needle), str(info.value)


def test_check_scenario_finds_what_a_file_would(kelly):
    import copy
    broken = copy.deepcopy(kelly)
    broken.camera.cx = math.nan
    with pytest.raises(ScenarioError, match=r"^scenario 'kelly-circle': camera.cx: must be a "
                                            r"finite number, got nan$"):
        vservo.check_scenario(broken)
    broken = copy.deepcopy(kelly)
    broken.controller.K = [100.0, -1.0]
    with pytest.raises(ScenarioError, match=r"controller.K\[1\]: must be > 0, got -1$"):
        vservo.check_scenario(broken)


# -------------------------------------------------------------------- plan_hybrid_task


def test_plan_hybrid_task_checks_its_scenario_and_camera():
    scenario = vservo.load_scenario("puma-hybrid")
    truth = ch_parameters_from_camera(scenario.camera)
    with pytest.raises(ScenarioError, match="expected a PumaHybridScenario"):
        vservo.plan_hybrid_task(vservo.load_scenario("kelly-circle"), truth)
    import copy
    broken = copy.deepcopy(scenario)
    broken.hybrid.distance_m = math.inf
    with pytest.raises(ScenarioError, match="hybrid.distance_m: must be a finite number"):
        vservo.plan_hybrid_task(broken, truth)
    import dataclasses as dc
    with pytest.raises(ValueError, match="the camera's a has non-finite values"):
        vservo.plan_hybrid_task(scenario, dc.replace(truth, a=np.array([np.nan, 0, 1])))


# ----------------------------------------------------------------------------- calibrate


@pytest.mark.parametrize("scale, name", [(1e300, "P"), (1e200, "P"), (1e12, "IJ")])
def test_calibrate_refuses_numbers_no_camera_sees(scale, name):
    # 1e300 m once overflowed inside SciPy: "Encountering floating point overflow".
    rng = np.random.default_rng(0)
    P, IJ = rng.uniform(-1, 1, (20, 3)), rng.uniform(0, 500, (20, 2))
    if name == "P":
        P = P * scale
    else:
        IJ = IJ * scale
    with pytest.raises(ValueError, match=rf"^{name} has values beyond 1e\+06 in magnitude at "
                                         r"row\(s\) \[0, 1, 2"):
        vservo.calibrate(P, IJ)
