"""``vservo calibrate``: CH's camera calibration from a scenario's motion or a user's points."""

import csv
import math
import sys
from array import array
from pathlib import Path

import numpy as np

from vservo.cli.output import print_json, print_table
from vservo.diagrams.puma import RunCalibration
from vservo.diagrams.scenario import load_scenario, option_override
from vservo.diagrams.scenario_types import PumaCalibrationScenario, PumaHybridScenario
from vservo.systems.calibration import CENTRE_SD_LIMIT, calibrate

__all__ = ["register", "read_points_csv", "COLUMNS"]

COLUMNS = ("x", "y", "z", "I", "J")
"""Header of a calibration CSV: world point (m) and its image coordinates (pixels)."""

CONDITIONING_HELP = (
    "Every result is judged against the noise it shows: the reprojection residual implies "
    "an image noise, the least squares carries it to the camera centre, and a centre whose "
    f"uncertainty (1 sigma) exceeds {100 * CENTRE_SD_LIMIT:g} % of its distance from the "
    "points is refused (exit 1; beyond that the linear estimate's error outgrows its "
    "stated uncertainty): nearly coplanar, nearly collinear or too few points, or too much "
    "noise. Above half of it the result carries a warning (on stderr and in the JSON's "
    "'warnings'; exit 0). The figures are printed, and are the JSON's 'conditioning'.")
"""The rule of the calibration's conditioning, for the command's help."""


def register(sub) -> None:
    """Add the ``calibrate`` command."""
    p = sub.add_parser("calibrate", help="calibrate a camera (CH eq. 9-12): from a scenario's "
                       "calibration motion, or from your own points (--points FILE.csv)",
                       description="Calibrate a camera by CH's linear method (CH eq. 9-12), "
                       "from a scenario's calibration motion or from your own points.",
                       epilog=CONDITIONING_HELP)
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", default=None,
                   help="a scenario with a calibration motion (puma-calibration, puma-hybrid)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario value (repeatable)")
    p.add_argument("--points", metavar="FILE.csv", default=None,
                   help="calibrate from a CSV with the header x,y,z,I,J (m, pixels)")
    p.add_argument("--noise-px", type=float, default=None, metavar="S",
                   help="Gaussian noise added to the measured image coordinates (px)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="seed of the point layout and of the noise")
    p.add_argument("--camera", choices=("rendered", "analytic"), default=None,
                   help="rendered camera and feature extractor, or analytic projection")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_calibrate)


def read_points_csv(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read calibration points from a UTF-8 CSV with the header x,y,z,I,J.

    Columns may come in any order, other columns are ignored, a byte-order mark and
    blank lines are allowed. Every row must have as many cells as the header and
    finite numbers in the five columns.

    Returns
    -------
    P : ndarray
        (N, 3) world points (m).
    IJ : ndarray
        (N, 2) image coordinates (pixels).
    lines : ndarray
        (N,) the file line (1-based) each point starts on, to name it in messages.

    Raises
    ------
    ValueError
        Naming the file and, for a bad row, its line and the column.

    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    values, lines = array("d"), array("q")
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            reader = csv.reader(handle)
            rows = _numbered(reader)
            line, header = next(rows, (1, None))
            if header is None:
                raise ValueError(f"{path}: empty file (expected the header {','.join(COLUMNS)})")
            index = _column_index(path, line, header)
            for line, row in rows:
                if len(row) != len(header):
                    raise ValueError(f"{path}: line {line}: {len(row)} cells, expected "
                                     f"{len(header)}")
                values.extend(_number(path, line, column, row[i])
                              for column, i in zip(COLUMNS, index, strict=True))
                lines.append(line)
    except UnicodeDecodeError:
        raise ValueError(_not_utf8(path)) from None
    except csv.Error as e:
        raise ValueError(f"{path}: line {reader.line_num}: {e}") from None
    data = np.frombuffer(values, dtype=float).reshape(-1, len(COLUMNS))
    return data[:, :3], data[:, 3:], np.frombuffer(lines, dtype=np.int64)


def _numbered(reader):
    """Yield (first line, cells) of each row of a csv reader that is not blank."""
    end = 0
    for row in reader:
        start, end = end + 1, reader.line_num
        if any(cell.strip() for cell in row):
            yield start, row


def _column_index(path: Path, line: int, header: list[str]) -> list[int]:
    """Where each of COLUMNS is in ``header``, or ValueError."""
    header = [h.strip() for h in header]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: line {line}: missing column(s) {', '.join(missing)} "
                         f"(the header must be {','.join(COLUMNS)})")
    twice = [c for c in COLUMNS if header.count(c) > 1]
    if twice:
        raise ValueError(f"{path}: line {line}: the header names column {twice[0]} twice")
    return [header.index(c) for c in COLUMNS]


def _number(path: Path, line: int, column: str, cell: str) -> float:
    """The finite number in ``cell``, or ValueError naming the file, line and column."""
    try:
        value = float(cell)
    except ValueError:
        raise ValueError(f"{path}: line {line}: {cell.strip()!r} in column {column} is not a "
                         "number") from None
    if not math.isfinite(value):
        raise ValueError(f"{path}: line {line}: {cell.strip()!r} in column {column} is not "
                         "finite")
    return value


def _not_utf8(path: Path) -> str:
    """The message for a file that is not UTF-8: the line and the first bad byte."""
    data = path.read_bytes()
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        return f"{path}: line {line}: not UTF-8 text (byte {e.start} is {data[e.start]:#04x})"
    return f"{path}: not UTF-8 text"  # the file changed after it was read


_SCENARIO_OPTIONS = (("--noise-px", "noise_px"), ("--seed", "seed"), ("--camera", "camera"),
                    ("--set", "overrides"))
"""Options of a scenario's calibration run, meaningless with --points."""


def _calibrate(args) -> int:
    if args.points and args.scenario:
        raise ValueError("give either a SCENARIO or --points FILE.csv, not both")
    if args.points:
        given = [option for option, name in _SCENARIO_OPTIONS
                 if getattr(args, name) not in (None, [])]
        if given:
            verb = "applies" if len(given) == 1 else "apply"
            raise ValueError(f"{' and '.join(given)} {verb} only to a scenario's calibration "
                             f"run, not to --points {args.points}")
        P, IJ, lines = read_points_csv(args.points)
        try:
            result = calibrate(P, IJ, name_point=lambda i: f"line {lines[i]}")
        except ValueError as e:
            raise ValueError(f"{args.points}: {e}") from None
        return _report(result.as_dict(), None, None, args)
    if not args.scenario:
        raise ValueError("give a SCENARIO (e.g. puma-calibration) or --points FILE.csv")
    overrides = list(args.overrides)
    for option, key, value in (("--noise-px", "calibration.noise_px", args.noise_px),
                               ("--seed", "calibration.seed", args.seed),
                               ("--camera", "simulation.camera", args.camera)):
        if value is not None:
            overrides.append(option_override(option, key, value))
    scenario = load_scenario(args.scenario, overrides)
    if not isinstance(scenario, PumaCalibrationScenario | PumaHybridScenario):
        raise ValueError(f"scenario '{scenario.name}' has no calibration motion "
                         "(use puma-calibration or puma-hybrid)")
    run = RunCalibration(scenario, progress=not args.json)
    if run.result is None:
        raise RuntimeError(f"the calibration run {run.log.stop_reason}")
    return _report(run.result.as_dict(), run.truth.as_dict() | {"C": run.truth.C.tolist()},
                   run.errors(), args)


def _report(estimate: dict, truth: dict | None, errors: dict | None, args) -> int:
    out = dict(estimate)
    if truth is not None:
        out["truth"], out["errors"] = truth, errors
    if args.json:
        print_json(out)
    else:
        _print_text(estimate, truth, errors)
    for warning in estimate["warnings"]:
        print(f"vservo: warning: {warning}", file=sys.stderr)
    return 0


def _print_text(estimate: dict, truth: dict | None, errors: dict | None) -> None:
    """Print the estimate as a table and its diagnostics as sentences."""
    rows = [[k, np.round(estimate[k], 6).tolist() if isinstance(estimate[k], list)
             else estimate[k], "" if truth is None or k not in truth
             else np.round(truth[k], 6).tolist() if isinstance(truth[k], list) else truth[k]]
            for k in ("H", "V", "a", "C_H", "C_V", "C_a", "C")]
    print_table(rows, headers=("", "estimate", "truth" if truth else ""))
    c = estimate["conditioning"]
    print(f"normalised by {estimate['normalised_by']}; {estimate['points']} points; "
          f"reprojection RMS {estimate['reprojection_rms_px']:.3f} px; condition number "
          f"{estimate['condition_number']:.3g}")
    print(f"uncertainty (1 sigma, from the {c['noise_px']:.2f} px of image noise the residual "
          f"implies): camera centre {1e3 * c['C_sd_m']:.1f} mm, "
          f"{100 * c['C_sd_relative']:.2g} % of its distance {c['distance_m']:.3g} m (refused "
          f"above {100 * CENTRE_SD_LIMIT:g} %); a {c['a_sd_deg']:.3f} deg; point cloud "
          f"thickness {c['flatness']:.2g} of its extent")
    print(f"I and J systems disagree on a by {estimate['a_disagreement_deg']:.3f} deg (the "
          f"noise explains {c['a_disagreement_sd_deg']:.3f} deg) and on C_a by "
          f"{estimate['C_a_disagreement']:.4g} m (CH section 3, issue 3)")
    if errors:
        print(f"errors: camera centre {1e3 * errors['camera_centre_m']:.2f} mm, a "
              f"{errors['a_angle_deg']:.3f} deg; the true camera reprojects the recorded "
              f"points with {errors['true_camera_reprojection_rms_px']:.3f} px RMS")
