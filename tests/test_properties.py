"""Property-based tests (Hypothesis) of the solver and of every reader of user input.

The examples are derandomized by the ``ci`` profile of ``conftest.py``, so each run
draws the same ones; ``HYPOTHESIS_PROFILE=explore`` draws new ones.
"""


import math

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vservo.cli.calibrate_cmd import COLUMNS, read_points_csv
from vservo.cli.main import build_parser
from vservo.diagrams.scenario import (
    ScenarioError,
    check_scenario,
    load_scenario,
    scenario_to_data,
    schema_keys,
)
from vservo.diagrams.scenario_types import KellyScenario, Scenario
from vservo.systems.calibration import MIN_POINTS, CalibrationError, calibrate
from vservo.systems.camera import CameraConfig
from vservo.systems.ch_projection import ch_parameters_from_camera, ch_project
from vservo.systems.feature_extractor import DiscSearch, find_dark_discs
from vservo.systems.open_loop import ch_open_loop_point as open_loop_point
from vservo.systems.robots import load_parameters, parse_configuration
from vservo.systems.target import expression_target

EPS = np.finfo(float).eps
FAST = settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])


def one_line(message: str) -> bool:
    """Whether ``message`` is one non-empty line."""
    return bool(message) and len(message.splitlines()) == 1


# ------------------------------------------------------------------- the calibration


def rotation(q) -> np.ndarray:
    """Rotation matrix of the (not necessarily unit) quaternion q = [w, x, y, z]."""
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


@st.composite
def cameras(draw) -> CameraConfig:
    """A camera anywhere in a 10 m box, in any orientation, 160-2000 px wide, f 200-5000 px."""
    width, height = draw(st.integers(160, 2000)), draw(st.integers(120, 1600))
    fx = draw(st.floats(200.0, 5000.0))
    fy = fx * draw(st.floats(0.8, 1.25))
    cx, cy = draw(st.floats(0.3, 0.7)) * width, draw(st.floats(0.3, 0.7)) * height
    C = draw(st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3))
    q = draw(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4)
             .filter(lambda q: np.linalg.norm(q) > 0.1))
    R = rotation(q)
    return CameraConfig(width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy, position=C,
                        look_at=list(np.add(C, R[:, 2])), up=list(-R[:, 1]))


def in_view(camera: CameraConfig, u, v, Z) -> np.ndarray:
    """World points seen at pixels (u, v) at depths Z along the optical axis."""
    p_C = np.column_stack([(u - camera.cx) / camera.fx * Z, (v - camera.cy) / camera.fy * Z, Z])
    return camera.C + p_C @ camera.R_WC.T


@st.composite
def views(draw, min_points=MIN_POINTS, max_points=60):
    """(camera, P, rng): n points uniform in the image, 0.2-15 m deep, depth ratio 1.05-3."""
    camera = draw(cameras())
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    count = draw(st.integers(min_points, max_points))
    near = draw(st.floats(0.2, 5.0))
    far = near * draw(st.floats(1.05, 3.0))
    u = rng.uniform(0.0, camera.width - 1.0, count)
    v = rng.uniform(0.0, camera.height - 1.0, count)
    return camera, in_view(camera, u, v, rng.uniform(near, far, count)), rng


def relative_error(estimate, truth) -> float:
    return float(np.linalg.norm(np.subtract(estimate, truth)) / np.linalg.norm(truth))


@settings(max_examples=60)
@given(views())
def test_calibration_recovers_any_camera_from_exact_data(view):
    # Measured over 6000 drawn examples: relative error of H, V, a at most 7.5e-11 and at
    # most 19.5 eps times the (column-scaled) condition number, which reached 9e6.
    camera, P, _ = view
    truth = ch_parameters_from_camera(camera)
    result = calibrate(P, camera.project(P))
    bound = min(1e-9, 100 * EPS * result.condition_number)
    for field in ("H", "V", "a"):
        assert relative_error(getattr(result.params, field), getattr(truth, field)) <= bound
    assert np.linalg.norm(result.C - camera.C) <= bound * max(1.0, np.linalg.norm(camera.C))
    k = ("a_x", "a_y", "a_z").index(result.normalised_by)  # the largest |a_k|, or a tie
    assert abs(truth.a[k]) >= np.max(np.abs(truth.a)) - 1e-9


@settings(max_examples=60)
@given(views(), st.floats(0.01, 2.0))
def test_calibration_with_noise_is_a_camera_or_an_error(view, sigma):
    # With noise the linear solve is no longer exact. Whatever it returns must still be a
    # camera with every point in front; with few points, much noise or a near-affine
    # view the estimate may leave points behind it, fit worse than no camera at all, or
    # leave its centre undetermined by the noise, and then it is an error.
    camera, P, rng = view
    IJ = camera.project(P) + rng.normal(0.0, sigma, (len(P), 2))
    try:
        result = calibrate(P, IJ)
    except CalibrationError as e:
        assert one_line(str(e)), str(e)
        assert any(reason in str(e) for reason in (
            "in front of it", "more than their spread", "centre is not determined")), str(e)
        return
    p = result.params
    assert np.isclose(np.linalg.norm(p.a), 1.0, rtol=1e-12)
    assert np.all(P @ p.a - p.C_a > 0)
    np.testing.assert_allclose(result.residuals_px, ch_project(P, p).T - IJ, atol=1e-9)
    assert np.isclose(result.reprojection_rms_px, np.sqrt(np.mean(result.residuals_px**2)))


DEGENERATE = ("coplanar", "collinear", "too few", "repeated", "one depth", "plane and one",
              "one pixel", "one column", "behind")


@settings(max_examples=90)
@given(views(MIN_POINTS + 1, 40), st.sampled_from(DEGENERATE), st.data())
def test_degenerate_calibration_data_is_an_error_never_an_answer(view, kind, data):
    camera, P, rng = view
    n = len(P)
    if kind in ("coplanar", "plane and one"):  # on the plane through the first three
        s, t = rng.uniform(-1.0, 1.0, (2, n))
        plane = P[0] + np.outer(s, P[1] - P[0]) + np.outer(t, P[2] - P[0])
        P = plane if kind == "coplanar" else np.vstack([plane[:-1], P[3]])
    elif kind == "collinear":
        P = P[0] + np.outer(rng.uniform(-1.0, 1.0, n), P[1] - P[0])
    elif kind == "too few":
        P = P[:data.draw(st.integers(0, MIN_POINTS - 1))]
    elif kind == "repeated":
        again = P[:data.draw(st.integers(1, n - 1))]
        P = np.vstack([P, again])[rng.permutation(n + len(again))]
    elif kind == "one depth":
        depth = (P[0] - camera.C) @ camera.R_WC[:, 2]
        P = in_view(camera, *camera.project(P).T, np.full(n, depth))
    IJ = camera.project(P) if len(P) else np.zeros((0, 2))
    if kind == "one pixel":
        IJ = np.tile(IJ[0], (n, 1))
    elif kind == "one column":
        IJ[:, 0] = IJ[0, 0]
    elif kind == "behind":  # mirrored through the centre: same image, behind the camera
        k = data.draw(st.integers(1, n // 2))
        P[:k] = 2 * camera.C - P[:k]
    with pytest.raises(CalibrationError) as info:
        calibrate(P, IJ)
    assert one_line(str(info.value))


# ------------------------------------------------------------------ the calibration CSV


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("properties")


NUMBER_LIKE = ("nan", "-inf", "inf", "1e999", "0x10", "1_0", "1,5", "", " ", "--1", "1e",
               "\ufeff", "\x00", '"', '"1"', "1\n2")
cells = st.one_of(st.floats(allow_nan=False, allow_infinity=False).map(repr),
                  st.integers(-10**6, 10**6).map(str), st.sampled_from(NUMBER_LIKE),
                  st.text(max_size=6))
headers = st.one_of(st.just(list(COLUMNS)), st.permutations(list(COLUMNS) + ["note"]),
                    st.lists(st.sampled_from(list(COLUMNS) + ["X", " x ", ""]), max_size=7))


@st.composite
def csv_texts(draw) -> bytes:
    """CSV-like bytes: a header (or not), rows of number-like cells, blank lines, a BOM."""
    lines = [",".join(draw(headers))] + [",".join(row) for row in draw(st.lists(
        st.lists(cells, min_size=0, max_size=7), max_size=12))]
    lines = [line for line in lines for _ in range(draw(st.integers(1, 2)))]
    end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    bom = draw(st.sampled_from(["", "\ufeff"]))
    return (bom + end.join(lines) + draw(st.sampled_from(["", end]))).encode(
        draw(st.sampled_from(["utf-8", "utf-16", "latin-1"])), errors="replace")


@FAST
@given(st.one_of(csv_texts(), st.binary(max_size=300)))
def test_csv_reader_gives_points_or_one_line_naming_the_file(folder, content):
    path = folder / "points.csv"
    path.write_bytes(content)
    try:
        P, IJ, lines = read_points_csv(path)
    except ValueError as e:
        assert one_line(str(e)) and str(e).startswith(f"{path}: "), str(e)
        return
    assert P.shape == (len(lines), 3) and IJ.shape == (len(lines), 2)
    assert np.all(np.isfinite(P)) and np.all(np.isfinite(IJ))
    assert np.all(np.diff(lines) > 0) and np.all(lines >= 2)


@FAST
@given(st.lists(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=5,
                         max_size=5), max_size=30),
       st.permutations(list(COLUMNS) + ["id"]), st.lists(st.booleans(), min_size=31,
                                                        max_size=31),
       st.sampled_from(["", "\ufeff"]))
def test_csv_reader_reads_back_what_was_written(folder, rows, header, blank_after, bom):
    path = folder / "points.csv"
    order = [COLUMNS.index(c) if c in COLUMNS else None for c in header]
    lines, expected = [",".join(header)], []
    for i, row in enumerate(rows):
        lines.append(",".join("row" if k is None else repr(row[k]) for k in order))
        expected.append(len(lines))
        if blank_after[i]:
            lines.append("")
    path.write_text(bom + "\n".join(lines) + "\n", encoding="utf-8")
    P, IJ, read_lines = read_points_csv(path)
    np.testing.assert_array_equal(np.hstack([P, IJ]), np.array(rows).reshape(-1, 5))
    np.testing.assert_array_equal(read_lines, expected)


# --------------------------------------------------------------------- --set overrides


KELLY_KEYS = schema_keys(KellyScenario)
key_parts = st.one_of(st.sampled_from(sorted({p for k in KELLY_KEYS for p in k.split(".")})),
                      st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,6}", fullmatch=True),
                      st.text(max_size=5))
keys = st.one_of(
    st.sampled_from(KELLY_KEYS),
    st.tuples(st.sampled_from(KELLY_KEYS), st.integers(0, 3)).map(lambda t: f"{t[0]}[{t[1]}]"),
    st.lists(key_parts, min_size=1, max_size=4).map(".".join))
yaml_values = st.one_of(
    st.floats().map(repr), st.integers(-10**20, 10**20).map(str),
    st.sampled_from(["true", "no", "null", "~", "", "[]", "{}", "[1, 2]", "[0.1, -2]",
                     "[[1]]", "{a: 1}", "tanh", "analytic", "'x'", "[1, 2", "*a", "&a 1",
                     "!!binary aGk=", "- 1", "!Foo 1", "1e999", ".nan", "2001-01-01"]),
    st.text(max_size=10))


@FAST
@given(keys, st.sampled_from(["=", "", " = ", "=="]), yaml_values)
def test_set_gives_a_scenario_or_one_line_naming_the_key(key, sep, value):
    text = f"{key}{sep}{value}"
    try:
        scenario = load_scenario("kelly-circle", [text])
    except ScenarioError as e:
        message = str(e)
        assert one_line(message), message
        named = text if "=" not in text else text.partition("=")[0].strip()
        # The key, or, where the model rejects the value (CameraConfig's checks, or one
        # value against another: T_v against T_c), the section of the scenario it is in.
        rejected_in = message.partition(".yaml: ")[2].startswith(named.split(".")[0])
        assert named in message or repr(named)[1:-1] in message or rejected_in, message
        return
    assert isinstance(scenario, Scenario)


# -------------------------------------------------------------------------- --q values


@FAST
@given(st.one_of(st.text(max_size=20),
                 st.lists(st.one_of(st.floats().map(repr), st.text(max_size=4)), min_size=1,
                          max_size=3).map(",".join)))
def test_configuration_parser_gives_joint_values_or_one_line(text):
    params = load_parameters("cicese")
    try:
        q = parse_configuration(text, params)
    except ValueError as e:
        assert one_line(str(e)) and repr(text.strip()) in str(e), str(e)
        return
    assert q.shape == (params.num_joints,) and np.all(np.isfinite(q))


@FAST
@given(st.lists(st.floats(-10.0, 10.0), min_size=2, max_size=2))
def test_any_numeric_configuration_reaches_the_parser(values):
    text = ",".join(repr(x) for x in values)
    for argv in (["model", "cicese", "--q", text], ["model", "cicese", f"--q={text}"]):
        assert build_parser().parse_args(argv).q == text
    np.testing.assert_array_equal(parse_configuration(text, load_parameters("cicese")), values)


# ------------------------------------------------------------------ scenario YAML files


scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20), st.floats(),
                    st.text(max_size=8))
documents = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.one_of(st.sampled_from(["kind", "name", "robot", "camera", "timing",
                                               "controller", "model", "preset", "T_c"]),
                              st.text(max_size=6), st.integers(-3, 3)), inner, max_size=4)),
    max_leaves=12)
kinds = st.sampled_from(["kelly", "puma-calibration", "puma-hybrid"])


def assert_scenario_or_one_line_naming(path) -> None:
    """Loading ``path`` gives a scenario, or a ScenarioError of one line naming the file."""
    try:
        scenario = load_scenario(str(path))
    except ScenarioError as e:
        assert one_line(str(e)) and str(e).startswith(f"{path}: "), str(e)
        return
    assert isinstance(scenario, Scenario)


@FAST
@given(st.one_of(documents.map(lambda d: yaml.safe_dump(d, allow_unicode=True)),
                 st.tuples(kinds, documents).map(lambda t: yaml.safe_dump(
                     {"kind": t[0], "robot": t[1]}, allow_unicode=True)),
                 st.text(max_size=60)))
def test_scenario_file_gives_a_scenario_or_one_line_naming_the_file(folder, text):
    path = folder / "mine.yaml"
    path.write_text(text, encoding="utf-8")
    assert_scenario_or_one_line_naming(path)


BUILTINS = {name: load_scenario(name) for name in ("kelly-circle", "puma-calibration",
                                                   "puma-hybrid")}


@FAST
@given(st.sampled_from(sorted(BUILTINS)), st.data())
def test_a_builtin_with_one_value_replaced_gives_a_scenario_or_one_line(folder, name, data):
    original = scenario_to_data(BUILTINS[name])
    key = data.draw(st.sampled_from(schema_keys(type(BUILTINS[name]))))
    node = original
    *parents, last = key.split(".")
    for part in parents:
        node = node[part]
    node[last] = data.draw(documents)
    path = folder / "mine.yaml"
    path.write_text(yaml.safe_dump(original, allow_unicode=True), encoding="utf-8")
    assert_scenario_or_one_line_naming(path)


# ------------------------------------------------------------------ the feature extractor


IMAGE = (200, 160)
SUPERSAMPLE = 8
SEARCH = DiscSearch(min_area_px=20.0, max_area_px=1000.0)


@st.composite
def one_disc_images(draw):
    """(image, true centre): one dark disc, r 5-15 px, on a lit, noisy, blurred background.

    The background is 120-240 grey levels with a linear light gradient of up to +-20 %
    across the image; the disc darkens it by 35-90 %; Gaussian blur sigma 0-1.2 px; pixel
    noise sigma 0-4 levels but at most contrast * sqrt(disc area / image area) / 2. That
    last limit is the extractor's: Otsu's threshold splits the background's own noise
    instead of separating a disc this small (measured: at contrast / noise below about
    0.8 / sqrt(area fraction) discs are missed or noise specks reported).
    """
    width, height = IMAGE
    r = draw(st.floats(5.0, 15.0))
    u = draw(st.floats(r + 6.0, width - 1.0 - r - 6.0))
    v = draw(st.floats(r + 6.0, height - 1.0 - r - 6.0))
    background, darken = draw(st.floats(120.0, 240.0)), draw(st.floats(0.35, 0.9))
    gx, gy = draw(st.floats(-0.4, 0.4)), draw(st.floats(-0.4, 0.4))
    noise_limit = background * darken * math.sqrt(math.pi * r * r / (width * height)) / 2
    noise = draw(st.floats(0.0, min(4.0, noise_limit)))
    blur = draw(st.floats(0.0, 1.2))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    # Pixel (i, j) is centred at (i, j): the disc's coverage of each pixel from 8 x 8
    # samples at the centres of its sub-pixels.
    s = SUPERSAMPLE
    fine_u = (np.arange(width * s) + 0.5) / s - 0.5
    fine_v = (np.arange(height * s) + 0.5) / s - 0.5
    inside = (fine_u[None, :] - u) ** 2 + (fine_v[:, None] - v) ** 2 <= r * r
    coverage = inside.reshape(height, s, width, s).mean(axis=(1, 3))
    x = np.linspace(-0.5, 0.5, width)[None, :]
    y = np.linspace(-0.5, 0.5, height)[:, None]
    image = background * (1 + gx * x + gy * y) * (1 - darken * coverage)
    if blur > 0.05:
        image = cv2.GaussianBlur(image, (0, 0), blur)
    image += rng.normal(0.0, noise, image.shape)
    return np.clip(np.round(image), 0, 255).astype(np.uint8), (u, v)


@FAST
@given(one_disc_images())
def test_feature_extractor_finds_the_one_disc(example):
    # Measured over 9000 drawn examples (Hypothesis targeting the error): at most 0.38 px
    # from the true centre, never a miss or a second disc. The bound is twice that.
    image, (u, v) = example
    discs = find_dark_discs(image, SEARCH).discs
    assert len(discs) == 1
    assert math.hypot(discs[0].u - u, discs[0].v - v) <= 0.75


# ------------------------------------------- hostile values, expressions, API arguments


HOSTILE_NUMBERS = st.one_of(
    st.floats(), st.integers(-10**30, 10**30),
    st.sampled_from([0, -0.0, 5e-324, 1e-300, 1e300, -1e300, 2**31, 2**32, 2**63, 2**64]))
hostile_texts = st.one_of(
    HOSTILE_NUMBERS.map(repr), yaml_values,
    st.sampled_from([".nan", ".inf", "-.inf", "{a: 1, a: 2}", "&a [*a]", "[" * 300,
                     "[" + ", ".join(["x"] * 500) + "]", "min(t)", "1/t", "sqrt(t)",
                     "sin(t) + 220", "x" * 2000]))


@FAST
@given(st.sampled_from(sorted(BUILTINS)), st.data(), hostile_texts)
def test_a_hostile_set_of_any_key_gives_a_checked_scenario_or_one_short_line(name, data,
                                                                             value):
    key = data.draw(st.sampled_from(schema_keys(type(BUILTINS[name]))))
    text = f"{key}={value}"
    try:
        scenario = load_scenario(name, [text])
    except ScenarioError as e:
        message = str(e)
        assert one_line(message) and len(message) <= 400, message
        assert message.startswith(("--set ", f"{BUILTINS[name].name}")) or key in message \
            or "/" in message.partition(":")[0], message
        return
    check_scenario(scenario)  # what loads is what Python would accept
    assert all(math.isfinite(x) for x in numbers_in(scenario_to_data(scenario)))


def numbers_in(data):
    """Every number in plain data."""
    if isinstance(data, dict):
        return [x for v in data.values() for x in numbers_in(v)]
    if isinstance(data, list):
        return [x for v in data for x in numbers_in(v)]
    return [data] if isinstance(data, int | float) and not isinstance(data, bool) else []


@FAST
@given(st.recursive(st.one_of(st.sampled_from(["t", "pi", "0", "1", "2.5", "-1", "1e308",
                                                "x", "True", "''"])),
                    lambda inner: st.one_of(
                        st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**", "%"]),
                                  inner).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
                        st.tuples(st.sampled_from(["sin", "cos", "tan", "exp", "log", "sqrt",
                                                   "tanh", "abs", "min", "max", "print"]),
                                  st.lists(inner, max_size=3)).map(
                            lambda t: f"{t[0]}({', '.join(t[1])})")),
                    max_leaves=8))
def test_a_target_expression_is_a_target_finite_at_zero_or_one_line(text):
    try:
        target = expression_target(text, "220 + 0*t")
    except ValueError as e:
        assert one_line(str(e)) and len(str(e)) <= 400, str(e)
        return
    assert np.all(np.isfinite(target(0.0)))


@FAST
@given(st.one_of(HOSTILE_NUMBERS, st.text(max_size=3), st.none()),
       st.one_of(HOSTILE_NUMBERS, st.none()), st.one_of(HOSTILE_NUMBERS, st.text(max_size=3)))
def test_open_loop_point_is_a_finite_point_or_one_line(I, J, d):
    camera = ch_parameters_from_camera(CameraConfig(position=[0, 0, 2], look_at=[0, 0, 0]))
    try:
        point = open_loop_point(I, J, d, camera)
    except ValueError as e:
        assert one_line(str(e)) and len(str(e)) <= 400, str(e)
        return
    assert np.all(np.isfinite(point))
