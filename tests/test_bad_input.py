"""Faults and bad input: each case reproduced, then a clear one-line answer (issue "Faults and
bad input"). Command-line cases run the real ``vservo`` console script."""

import argparse
import importlib.metadata
import json
import tracemalloc

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from synthetic_images import disc_image

from vservo.analysis.batch.plot import metric_columns, metrics, plot_sweep
from vservo.analysis.batch.sweep import METADATA_KEY
from vservo.analysis.batch.worker import run_sample
from vservo.cli.calibrate_cmd import read_points_csv
from vservo.cli.main import build_parser
from vservo.diagrams.scenario import (
    SCENARIOS_DIR,
    ScenarioError,
    load_scenario,
    scenario_to_data,
)
from vservo.systems.calibration import CalibrationError, calibrate
from vservo.systems.camera import CameraConfig
from vservo.systems.ch_projection import ch_parameters_from_camera
from vservo.systems.feature_extractor import to_gray
from vservo.systems.robots import load_parameters, parse_configuration

CAMERA = CameraConfig(width=512, height=480, fx=1600, fy=1600, cx=255.5, cy=239.5,
                      position=[1.9, 0.6, 1.25], look_at=[0.55, 0.0, 0.4], up=[0, 0, 1])


def points_in_view(camera, n, rng, depth=(1.0, 2.5)):
    """World points uniform in the image and in depth along the optical axis."""
    u = rng.uniform(0.0, camera.width - 1.0, n)
    v = rng.uniform(0.0, camera.height - 1.0, n)
    Z = rng.uniform(*depth, n)
    p_C = np.column_stack([(u - camera.cx) / camera.fx * Z, (v - camera.cy) / camera.fy * Z, Z])
    return camera.C + p_C @ camera.R_WC.T


def one_line_error(result, *needles):
    """Assert a non-zero exit with one ``vservo: error:`` line containing every needle."""
    assert result.returncode != 0, result.stdout
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("vservo: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


# ---------------------------------------------------------------- 1. many calibration points


def test_calibration_memory_is_linear_in_the_number_of_points():
    # 200 000 points: the homogeneous solve used to build the full 2N x 2N U of the SVD
    # (a 2.6 TB allocation here). Now every array is a few times 2N x 12.
    n = 200_000
    P = points_in_view(CAMERA, n, np.random.default_rng(11))
    IJ = CAMERA.project(P)
    tracemalloc.start()
    try:
        result = calibrate(P, IJ)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    tall = 2 * n * 12 * 8  # bytes of one 2N x 12 matrix of doubles
    assert peak < 10 * tall, peak / tall
    truth = ch_parameters_from_camera(CAMERA)
    assert result.points == n
    for field in ("H", "V", "a"):
        np.testing.assert_allclose(getattr(result.params, field), getattr(truth, field),
                                   rtol=0, atol=1e-9 * np.linalg.norm(getattr(truth, field)))
    np.testing.assert_allclose(result.C, CAMERA.C, rtol=0, atol=1e-9 * np.linalg.norm(CAMERA.C))
    assert result.reprojection_rms_px < 1e-7


def test_calibration_worse_than_no_camera_is_an_error():
    # Found by tests/test_properties.py: 7 points 1.0-1.2 m deep, 1.5 px of noise in a
    # 160 x 267 image. The linear solve's camera had every point in front but reprojected
    # them with an RMS of 1049 px, worse than the 57 px of predicting their centroid.
    camera = CameraConfig(width=160, height=267, fx=225, fy=225, cx=80, cy=100.125,
                          position=[0, 0, 0], look_at=[0.8988764, 0, -0.4382022], up=[0, -1, 0])
    rng = np.random.default_rng(2411)
    u, v, Z = rng.uniform(0, 159, 7), rng.uniform(0, 266, 7), rng.uniform(1.0, 1.2, 7)
    p_C = np.column_stack([(u - camera.cx) / camera.fx * Z, (v - camera.cy) / camera.fy * Z, Z])
    P = camera.C + p_C @ camera.R_WC.T
    IJ = camera.project(P) + rng.normal(0, 1.5, (7, 2))
    spread = np.sqrt(np.mean((IJ - IJ.mean(axis=0)) ** 2))
    with pytest.raises(CalibrationError, match=rf"an RMS of [\d.]+ px, more than their spread "
                                               rf"in the image \({spread:.1f} px\)"):
        calibrate(P, IJ)


# ------------------------------------------------------------------ 2. scenario YAML files


@pytest.mark.parametrize("content, needles", [
    (b"", ["mine.yaml: empty scenario file"]),
    (b"# nothing but a comment\n", ["mine.yaml: empty scenario file"]),
    (b"- kind: kelly\n- name: x\n", ["mine.yaml: a scenario must be a mapping", "got a list"]),
    (b"3\n", ["mine.yaml: a scenario must be a mapping", "got 3"]),
    (b"kelly circle\n", ["mine.yaml: a scenario must be a mapping", "got 'kelly circle'"]),
    (b"kind: kelly\nrobot: {model: cicese\n",
     ["mine.yaml: not valid YAML at line 3, column 1: expected ',' or '}'",
      "while parsing a flow mapping at line 2, column 8"]),
    (b"kind: kelly\nname: a: b\n",
     ["mine.yaml: not valid YAML at line 2, column 8: mapping values are not allowed"]),
    (b"kind: kelly\nname: *anchor\n",
     ["mine.yaml: not valid YAML at line 2, column 7: found undefined alias 'anchor'"]),
    (b"kind: kelly\nname: \x07\n",
     ["mine.yaml: not valid YAML at line 2, column 7: unacceptable character #x0007"]),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", ["mine.yaml: not a UTF-8 text file (byte 0"]),
    (b"1: 2\nkind: kelly\n", ["mine.yaml: 1: unknown key (a scenario's keys are text"]),
    (b"kind: [kelly]\n", ["mine.yaml: kind: unknown scenario kind ['kelly']"]),
])
def test_scenario_file_errors_are_one_line_naming_the_file(tmp_path, content, needles):
    path = tmp_path / "mine.yaml"
    path.write_bytes(content)
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    message = str(info.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, (needle, message)


@pytest.mark.parametrize("overrides, needle", [
    # Found by tests/test_properties.py.
    (["camera.width=0"], "--set camera.width=0: camera.width: must be in [1, 16384], got 0"),
    (["camera.position=[]"], "--set camera.position=[]: camera.position: must be 3 numbers"),
    (["timing.T_v\nx=1"], r"--set 'timing.T_v\nx=1': 'timing.T_v\nx': malformed key part "
                          r"'T_v\nx'"),
    (["timing\n.T_v=0.05"], r"--set 'timing\n.T_v=0.05': 'timing\n.T_v': malformed key part "
                            r"'timing\n'"),
    (["kind\n"], r"--set 'kind\n': expected dotted.key=value"),
    (["x\n=["], r"--set 'x\n=[': not valid YAML at line 1, column 2"),
    (["camera.preset=" + "long" * 100], "camera.preset: unknown camera preset 'longlong"),
    (["camera.preset=../cicese/pelican"], "camera.preset: unknown camera preset '../cicese"),
])
def test_override_errors_are_one_line_scenario_errors(overrides, needle):
    with pytest.raises(ScenarioError) as info:
        load_scenario("kelly-circle", overrides)
    assert "\n" not in str(info.value) and needle in str(info.value), str(info.value)


@pytest.mark.parametrize("content, needle", [
    # Found by tests/test_properties.py.
    ('kind: kelly\n"\\r": 1\n', r"mine.yaml: '\r': unknown key"),
    ('kind: kelly\nrobot: {"a\\nb": 1}\n', r"mine.yaml: robot.'a\nb': unknown key"),
    ('kind: "kel\\nly"\n', r"mine.yaml: kind: unknown scenario kind 'kel\nly'"),
])
def test_scenario_keys_and_kinds_with_line_breaks_are_one_line(tmp_path, content, needle):
    path = tmp_path / "mine.yaml"
    path.write_text(content)
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    assert "\n" not in str(info.value) and needle in str(info.value), str(info.value)


def test_scenario_file_with_a_byte_order_mark_loads(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_bytes(b"\xef\xbb\xbf" + (SCENARIOS_DIR / "kelly-static.yaml").read_bytes())
    builtin = scenario_to_data(load_scenario("kelly-static"))
    assert scenario_to_data(load_scenario(str(path))) == builtin | {"name": ""}


def test_show_of_an_empty_file_is_one_line(vservo, tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    one_line_error(vservo("show", path), f"{path}: empty scenario file")


# ------------------------------------------------------------ 3. negative and malformed --q


@pytest.mark.parametrize("argv", [
    ["model", "cicese", "--q", "-0.3,0.5"],
    ["model", "cicese", "--q=-0.3,0.5"],
    ["model", "cicese", "--json", "--q", "-0.3,0.5"],
    ["snapshot", "kelly-circle", "--q", "-0.3,0.5", "--out", "x.png"],
    ["snapshot", "kelly-circle", "--q", "-.3,0.5", "--out", "x.png"],
    ["snapshot", "kelly-circle", "--q=-3e-1,0.5", "--out", "x.png"],
])
def test_negative_configuration_is_a_value(argv):
    args = build_parser().parse_args(argv)
    assert args.q in ("-0.3,0.5", "-.3,0.5", "-3e-1,0.5")
    np.testing.assert_allclose(parse_configuration(args.q, load_parameters("cicese")),
                               [-0.3, 0.5])


def test_options_after_a_negative_configuration_are_still_options():
    args = build_parser().parse_args(["model", "cicese", "--q", "-0.3,0.5", "--json"])
    assert args.json and args.q == "-0.3,0.5"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["model", "cicese", "--q", "--json"])


def test_model_at_a_negative_configuration(vservo_json):
    data = vservo_json("model", "cicese", "--q", "-0.3,0.5")
    assert data["q"] == [-0.3, 0.5]


@pytest.mark.parametrize("text, needle", [
    ("0,,0.5", "item 2 is empty"),
    ("0.1,", "item 2 is empty"),
    ("0.1,abc", "item 2 'abc' is not a number"),
    ("0.1,nan", "item 2 'nan' is not finite"),
    ("-inf,0", "item 1 '-inf' is not finite"),
    ("kely", "item 1 'kely' is not a number"),
    ("0.1\n0.2", r"'0.1\n0.2'"),
])
def test_malformed_configuration_names_the_item(text, needle):
    with pytest.raises(ValueError) as info:
        parse_configuration(text, load_parameters("cicese"))
    message = str(info.value)
    assert "\n" not in message and needle in message, message
    assert message.startswith(f"malformed configuration {text!r}")
    assert "or a name (kelly, zero)" in message


@pytest.mark.parametrize("preset, needle", [
    # Issue 21: a path was read as a preset, and Drake's schema error reached the user.
    ("../puma560/toolbox", "--preset: unknown preset '../puma560/toolbox' of model 'cicese' "
                           "(known: pelican, reyes-kelly)"),
    ("p" * 5000, "--preset: unknown preset 'pppppppppppppppppppppppppp"),
])
def test_model_presets_are_names(preset, needle):
    args = build_parser().parse_args(["model", "cicese", "--preset", preset])
    with pytest.raises(ValueError) as info:
        args.func(args)
    assert str(info.value).startswith(needle) and len(str(info.value)) < 200, str(info.value)


def test_malformed_configuration_at_the_command_line(vservo):
    one_line_error(vservo("model", "cicese", "--q", "0.1,x"),
                   "malformed configuration '0.1,x': item 2 'x' is not a number")


# ---------------------------------------------------------------- 4. calibration CSV files


def exact_csv(path, n=20, seed=3, *, prefix=b"", rows=None):
    """Write ``n`` exact calibration points of CAMERA as CSV; return (P, IJ, text lines)."""
    P = points_in_view(CAMERA, n, np.random.default_rng(seed))
    IJ = CAMERA.project(P)
    lines = ["x,y,z,I,J"] + [",".join(f"{v:.17g}" for v in row) for row in np.hstack([P, IJ])]
    if rows:
        for index, text in rows.items():
            lines[index] = text
    path.write_bytes(prefix + ("\n".join(lines) + "\n").encode())
    return P, IJ, lines


def test_csv_non_finite_cell_is_named_by_its_file_line(tmp_path):
    path = tmp_path / "points.csv"
    _, _, lines = exact_csv(path)
    cells = lines[5].split(",")
    exact_csv(path, rows={5: ",".join([cells[0], "nan", *cells[2:]])})
    with pytest.raises(ValueError, match=rf"^{path}: line 6: 'nan' in column y is not finite"):
        read_points_csv(path)


def test_csv_duplicate_rows_are_named_by_their_file_lines(vservo, tmp_path):
    path = tmp_path / "points.csv"
    _, _, lines = exact_csv(path)
    exact_csv(path, rows={9: lines[4]})
    one_line_error(vservo("calibrate", "--points", path),
                   f"{path}: duplicate calibration points: line 5 and line 10 are the same point")


def test_csv_points_behind_the_camera_are_named_by_their_file_lines(tmp_path):
    path = tmp_path / "points.csv"
    P, IJ, _ = exact_csv(path)
    P[[5, 12]] = 2 * CAMERA.C - P[[5, 12]]  # the same image, behind the camera
    rows = ["x,y,z,I,J"] + [",".join(f"{v:.17g}" for v in row) for row in np.hstack([P, IJ])]
    path.write_text("\n\n".join(rows) + "\n")  # a blank line between rows: line = 2 i + 1
    P, IJ, lines = read_points_csv(path)
    np.testing.assert_array_equal(lines, 2 * np.arange(1, 21) + 1)
    with pytest.raises(CalibrationError, match=r"a.\(P_m - C\) has the other sign for line 13, "
                                               r"line 27 of 20"):
        calibrate(P, IJ, name_point=lambda i: f"line {lines[i]}")


def test_csv_line_numbers_count_quoted_line_breaks(tmp_path):
    path = tmp_path / "points.csv"
    path.write_text('x,y,z,I,J,note\n1,2,3,4,5,"two\nlines"\n1,2,3,4,five,\n')
    with pytest.raises(ValueError, match=rf"{path}: line 4: 'five' in column J is not a number"):
        read_points_csv(path)


@pytest.mark.parametrize("content, needle", [
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "line 1: not UTF-8 text (byte 0 is 0x89)"),
    (b"x,y,z,I,J\n1,2,3,4,5\n1,2,3,\xe9,5\n", "line 3: not UTF-8 text (byte 26 is 0xe9)"),
    (b"x,y,z,I,J\n1,2,3,4,\x005\n", r"line 2: '\x005' in column J is not a number"),
    (b"x,y,z,I,J\n1,2,3,4,5,6\n", "line 2: 6 cells, expected 5"),
    (b"x,y,z,x,I,J\n", "line 1: the header names column x twice"),
    (b"\n\n", "empty file (expected the header x,y,z,I,J)"),
    (b"x,y,z,I,J\n" + b"1" * 200_000 + b"\n", "line 2: field larger than field limit"),
])
def test_csv_errors_name_the_file(tmp_path, content, needle):
    path = tmp_path / "points.csv"
    path.write_bytes(content)
    with pytest.raises(ValueError) as info:
        read_points_csv(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message, message
    assert needle in message, message


def test_csv_header_with_a_byte_order_mark(tmp_path):
    path = tmp_path / "points.csv"
    P, IJ, _ = exact_csv(path, prefix="\ufeff".encode())
    read_P, read_IJ, lines = read_points_csv(path)
    np.testing.assert_array_equal(read_P, P)
    np.testing.assert_array_equal(read_IJ, IJ)
    np.testing.assert_array_equal(lines, np.arange(2, 22))


@pytest.mark.parametrize("option", [["--noise-px", "0.5"], ["--seed", "3"],
                                    ["--camera", "analytic"], ["--set", "nonsense.key=1"]])
def test_scenario_options_are_refused_with_points(tmp_path, option):
    path = tmp_path / "points.csv"
    exact_csv(path)
    args = build_parser().parse_args(["calibrate", "--points", str(path), *option])
    with pytest.raises(ValueError, match=rf"^{option[0]} applies only to a scenario's "
                                         rf"calibration run, not to --points {path}$"):
        args.func(args)


def test_scenario_options_with_points_at_the_command_line(vservo, tmp_path):
    path = tmp_path / "points.csv"
    exact_csv(path)
    one_line_error(vservo("calibrate", "--points", path, "--seed", "3", "--set", "a=1"),
                   f"--seed and --set apply only to a scenario's calibration run, not to "
                   f"--points {path}")


# ------------------------------------------------------------------- 5. features options


@pytest.fixture(scope="module")
def disc_png(tmp_path_factory):
    path = tmp_path_factory.mktemp("features") / "disc.png"
    cv2.imwrite(str(path), to_gray(disc_image((320.3, 240.7), 12.0)))
    return path


@pytest.mark.parametrize("options, message", [
    (["--min-area", "nan"], "--min-area nan: must be a positive number of pixels"),
    (["--min-area", "inf"], "--min-area inf: must be a positive number of pixels"),
    (["--min-area", "-5"], "--min-area -5: must be a positive number of pixels"),
    (["--max-area", "nan"], "--max-area nan: must be a positive number of pixels"),
    (["--max-area", "0"], "--max-area 0: must be a positive number of pixels"),
    (["--min-circularity", "nan"], "--min-circularity nan: must be between 0 and 1"),
    (["--min-circularity", "1.5"], "--min-circularity 1.5: must be between 0 and 1"),
    (["--max-count", "0"], "--max-count 0: must be at least 1"),
    (["--min-area", "500", "--max-area", "10"],
     "--min-area 500 is larger than --max-area 10"),
    (["--min-area", "5000"],
     "--min-area 5000 is larger than --max-area 3072 (the default, 1/100 of the image)"),
])
def test_features_options_are_checked(disc_png, options, message):
    args = build_parser().parse_args(["features", str(disc_png), *options])
    with pytest.raises(ValueError) as info:
        args.func(args)
    assert str(info.value) == message


def test_features_min_area_nan_at_the_command_line(vservo, disc_png):
    one_line_error(vservo("features", disc_png, "--min-area", "nan"),
                   "--min-area nan: must be a positive number of pixels")


# ----------------------------------------------------------------------- 6. sweep-plot


def subparser(name):
    """The parser of ``vservo NAME``."""
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return sub.choices[name]


def test_every_sweep_plot_option_has_help():
    parser = subparser("sweep-plot")
    undocumented = [a.dest for a in parser._actions if not a.help]
    assert not undocumented


@pytest.mark.parametrize("name, options", [
    ("kelly-static", {"duration": 0.2, "analysis": True}),
    ("puma-calibration", {}),
    ("puma-hybrid", {}),
])
@pytest.mark.slow
def test_sweep_plot_help_documents_every_metric_a_sweep_writes(name, options):
    scenario = load_scenario(name)
    row = run_sample(scenario_to_data(scenario), {"index": 0, "seed": 1, "values": {}},
                     {"camera": "analytic", **options})
    assert row["error"] is None
    columns = metric_columns([row], {"grid": [], "random": []})
    documented_by_kind = metrics()
    documented = set(documented_by_kind[scenario.kind]) | set(documented_by_kind["every kind"])
    if options.get("analysis"):
        documented |= set(documented_by_kind["with --analysis"])
    if scenario.robot.torque_limits:
        documented |= set(documented_by_kind["with torque limits on"])
    assert set(columns) == documented
    help_text = subparser("sweep-plot").format_help()
    for metric in columns:
        assert f"\n    {metric} " in help_text, metric


def sweep_file(path):
    """A small kelly sweep's Parquet file over controller.K and timing.T_v."""
    rows = [{"sample_id": i, "seed": 100 + i, "controller.K": K, "timing.T_v": T,
             "rms_feature_error_px": K * T, "final_feature_error_px": K + T,
             "spectral_radius": K * T / 10, "error": None, "stop_reason": None}
            for i, (K, T) in enumerate((K, T) for K in (100.0, 200.0) for T in (0.025, 0.05))]
    table = pa.Table.from_pylist(rows).replace_schema_metadata({METADATA_KEY: json.dumps(
        {"scenario": "kelly-static", "kind": "kelly", "grid": ["controller.K", "timing.T_v"],
         "random": []}).encode()})
    pq.write_table(table, path)
    return path


@pytest.mark.parametrize("x, y, metric, out, message", [
    ("controller.K", "timing.T_v", "rms_error", "map.png",
     "no metric 'rms_error' (its metrics: final_feature_error_px, rms_feature_error_px, "
     "spectral_radius; see vservo sweep-plot --help)"),
    ("controller.K", "timing.T_v", "stop_reason", "map.png", "no metric 'stop_reason'"),
    ("controller.K", "timing.T_v", "timing.T_v", "map.png", "no metric 'timing.T_v'"),
    ("K", "timing.T_v", "rms_feature_error_px", "map.png",
     "--x 'K' is not a swept parameter (swept: controller.K, timing.T_v)"),
    ("controller.K", "rms_feature_error_px", "rms_feature_error_px", "map.png",
     "--y 'rms_feature_error_px' is not a swept parameter"),
    ("controller.K", "timing.T_v", "rms_feature_error_px", "map.pdf",
     "--out map.pdf: the map is a PNG file (name it .png)"),
])
def test_sweep_plot_names_what_is_wrong(tmp_path, x, y, metric, out, message):
    path = sweep_file(tmp_path / "grid.parquet")
    with pytest.raises(ValueError) as info:
        plot_sweep(path, x, y, metric, out)
    assert str(info.value).startswith(f"{path}: " if "--out" not in message else "--out")
    assert message in str(info.value)


@pytest.mark.slow
def test_sweep_plot_unknown_metric_at_the_command_line(vservo, tmp_path):
    path = sweep_file(tmp_path / "grid.parquet")
    one_line_error(vservo("sweep-plot", path, "--x", "controller.K", "--y", "timing.T_v",
                          "--metric", "rms", "--out", tmp_path / "map.png"),
                   "no metric 'rms' (its metrics: final_feature_error_px")


# -------------------------------------------------------------------------- 7. --version


def test_version(vservo):
    result = vservo("--version")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"vservo {importlib.metadata.version('vservo')}"


# --------------------------------------------------------- 8. the last guard on an error line


def test_an_error_line_is_cut_to_its_longest(monkeypatch, capsys):
    # Issue 21: a message that quoted a whole value was 52 MB on one line. Messages are
    # short at their source; the command cuts whatever still is not, keeping both ends.
    from vservo.cli import scenario_cmds
    from vservo.cli.main import MAX_ERROR_LENGTH, main

    def long_error(args):
        raise ValueError("camera.fx: must be a number, got " + "[1, " * 100_000 + "] (the end)")

    monkeypatch.setattr(scenario_cmds, "_show", long_error)
    assert main(["show", "kelly-circle"]) == 1
    (line,) = capsys.readouterr().err.splitlines()
    message = line.removeprefix("vservo: error: ")
    assert len(message) == MAX_ERROR_LENGTH
    assert message.startswith("camera.fx: must be a number, got [1, [1, ")
    assert " [...] " in message and message.endswith("] (the end)")
