"""One start of a basin, run where Dask puts it: plain data in, one row out.

A start is a sample of the sweep machinery whose values are the start's coordinates
(:func:`vservo.analysis.basin.starts.axes_of`), not scenario keys: the marker's image (the
arm placed there at rest by its own inverse kinematics: the planar arm's, elbow as at
q(0), or any arm's rest point of the loop, the posture task fixing the joints the image
does not), the positions of two joints at rest, or the velocities of two joints at q(0);
the joints a start does not name are as at the scenario's start (q(0), qdot(0)). CH's
hybrid loop has its own placement (:mod:`vservo.analysis.basin.hybrid`). The run is the
scenario's own (``scheme_for(scenario).run``) with the start's q(0) and qdot(0) -- and,
for an arm of more than two joints, the scenario's posture task kept (the law's q_N is
q(0) unless ``controller.posture_deg`` says otherwise: the same loop for every start) --
and the start is classified from its log at every control instant (:func:`classify`):
the run's health first, then whether the true image error stayed within
``simulation.basin.tolerance_px`` from ``simulation.basin.settle_s`` on. The row holds
the whole start: one column per joint (:func:`~vservo.analysis.basin.outcome.padded`).
A Kelly start's run stops once its outcome is decided unless the basin says otherwise
(``early_stop``; :class:`~vservo.analysis.basin.outcome.EarlyStop`): its row is the same
but for when and why it stopped.
"""

import dataclasses as dc
import math

import numpy as np

from vservo.analysis.basin.hybrid import hybrid_staged
from vservo.analysis.basin.outcome import CAUSES, not_run, padded, ran_row, stop_rules
from vservo.analysis.batch.worker import Staged, chunk_rows, run_overrides
from vservo.analysis.equilibrium import kelly_equilibrium
from vservo.analysis.schemes import scheme_for
from vservo.diagrams.loop_diagram import many_runs
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import ScenarioError, check_scenario
from vservo.diagrams.scenario_types import MarkerNotInViewError

__all__ = ["run_start", "run_starts", "kelly_start", "start_state", "start_scenario",
           "image_placement"]


def image_placement(scenario, u: float, v: float, near=None) -> np.ndarray:
    """The joint positions (rad) that put the marker's true image at (u, v), at rest.

    The rest point of a static target at (u, v) (which may lie outside the image),
    :func:`~vservo.analysis.equilibrium.kelly_equilibrium`'s: the planar arm's inverse
    kinematics through the true camera, elbow as at q(0); any other arm's configuration
    imaging the marker there with the law's posture task at rest (for more than two
    joints, the one nearest the posture q_N among those imaging it), found from q(0).

    Parameters
    ----------
    scenario : KellyScenario or Setup
        The loop (its arm and true camera); its set-up (``resolve``) when placing many.
    u, v : float
        The marker's image (px).
    near : array-like, optional
        Joint positions (rad) the placement is continued from: an arm other than the
        paper's is searched from there, and each joint is taken within half a turn of its
        own there. By default the search starts at q(0) and the joints are wrapped into
        [-180, 180) deg.

    Returns
    -------
    numpy.ndarray
        One position per joint of the arm (rad).

    Raises
    ------
    ValueError
        When (u, v) is out of the arm's reach.

    """
    q = kelly_equilibrium(scenario, target=[float(u), float(v)], guess=near).q
    centre = np.zeros_like(q) if near is None else np.asarray(near, float)
    return (q - centre + math.pi) % (2 * math.pi) - math.pi + centre


def _numbered(values: dict, prefix: str) -> dict[int, float]:
    """{joint index from 0: value} of the start's values named ``<prefix><k>_deg``."""
    return {int(name[len(prefix):-len("_deg")]) - 1: float(value)
            for name, value in values.items()}


def start_state(scenario, over: str, values: dict) -> tuple[np.ndarray, np.ndarray]:
    """(q(0) deg, qdot(0) deg/s) of a start over ``over`` (image, joints or velocity).

    An image start is placed at rest by :func:`image_placement`; a joint start has the
    joints its values name there, the others at the scenario's q(0), at rest; a velocity
    start is at q(0) with the joints its values name at those rates, the others at the
    scenario's qdot(0) (at rest when it has none).

    Raises
    ------
    ValueError
        When an image start is out of the arm's reach.

    """
    q0 = np.array(scenario.robot.q0_deg, float)
    at_rest = np.zeros_like(q0)
    if over == "image":
        return np.degrees(image_placement(scenario, values["u_px"], values["v_px"])), at_rest
    prefix = "q" if over == "joints" else "qdot"
    state = (q0 if over == "joints" else
             np.array(scenario.robot.qdot0_deg or at_rest, float)).copy()
    for index, value in _numbered(values, prefix).items():
        state[index] = value
    return (state, at_rest) if over == "joints" else (q0, state)


def _degrees(name: str, values) -> dict[str, float]:
    """One column per joint: ``<name><k>_deg``."""
    return {f"{name}{k}_deg": float(x) for k, x in enumerate(values, start=1)}


def start_scenario(scenario, q, qdot):
    """The scenario started at (q, qdot) (deg, deg/s): the same loop, another start.

    For more than two joints the law's posture task keeps the scenario's posture q_N
    (q(0) unless ``controller.posture_deg`` says otherwise), which would otherwise follow
    the start's q(0). Checked as the same ``--set`` would be (``check_scenario``: the
    same refusals, in the same words), without writing and reading it as YAML.

    Raises
    ------
    ScenarioError
        When the start cannot be run (the camera does not see the marker there, a joint
        past its limits).

    """
    robot = dc.replace(scenario.robot, q0_deg=_floats(q), qdot0_deg=_floats(qdot))
    controller = scenario.controller
    if len(q) > 2 and not controller.posture_deg:
        controller = dc.replace(controller, posture_deg=_floats(scenario.robot.q0_deg))
    return check_scenario(dc.replace(scenario, robot=robot, controller=controller)).scenario


def _floats(values) -> list[float]:
    return [float(x) for x in values]


def kelly_start(scenario, over: str, values: dict, *, early_stop: bool = True) -> dict:
    """Run one start of Kelly's loop; its row (start, outcome, cause and figures).

    Parameters
    ----------
    scenario : KellyScenario
        The loop.
    over : {"image", "joints", "velocity"}
        What the start's values are (:func:`start_state`).
    values : dict
        The start's coordinates (:func:`vservo.analysis.basin.starts.axes_of`).
    early_stop : bool
        Stop the run once its outcome is decided
        (:func:`~vservo.analysis.basin.outcome.stop_rules`).

    Returns
    -------
    dict
        The start's q(0), one column per joint (and over ``velocity`` its qdot(0)), with
        how it ended (:func:`~vservo.analysis.basin.outcome.classify`), why, and how it
        ran (``form_note``).

    """
    staged = _kelly_staged(scenario, over, values, early_stop=early_stop)
    return staged.row if staged.start is None else staged.alone()


def _kelly_staged(scenario, over: str, values: dict, *, early_stop: bool) -> Staged:
    """A start of Kelly's loop ready to run (:func:`kelly_start`), or its row without one."""
    try:
        q, qdot = start_state(scenario, over, values)
    except ValueError as e:
        return Staged(row=not_run("unreachable", e))
    state = {**_degrees("q", q), **(_degrees("qdot", qdot) if over == "velocity" else {})}
    try:
        start = start_scenario(scenario, q, qdot)
    except ScenarioError as e:   # the camera does not see the marker there: no run
        if not isinstance(e.reason, MarkerNotInViewError):
            raise
        return Staged(row=not_run("outside_image", e, state))
    rule = stop_rules(scenario, start) if early_stop else None

    def alone() -> dict:
        handle = scheme_for(start).build(start)
        return ran_row(simulate(handle, stop_when=rule), start, handle.form_note, state)

    return Staged(row=state, start=start,
                  finish=lambda handle, log, note: ran_row(log, start, note, state),
                  alone=alone, stop_when=rule)


def run_starts(scenario_data: dict, samples: list[dict], options: dict) -> list[dict]:
    """Run a chunk of a basin's starts; their rows (as :func:`run_start`'s).

    ``options`` are a sweep's run options (camera, sampling, duration), ``basin``, the
    basin's description (``over``: which coordinates the values are; ``early_stop``:
    whether a Kelly start stops once its outcome is decided), and ``ensemble``: whether
    the chunk's runs are one ensemble where they can be (True by default; each run
    stopped early stops being stepped, the others go on).
    """
    basin = options["basin"]
    over = basin["over"]

    def prepare(scenario, sample) -> Staged:
        if over == "offset":
            return hybrid_staged(scenario, sample["values"], basin["direction_deg"])
        return _kelly_staged(scenario, over, sample["values"], early_stop=basin["early_stop"])

    with many_runs("a basin's worker"):
        rows = chunk_rows(scenario_data, samples, options, lambda _: run_overrides(options),
                          prepare, failed=lambda message: {"outcome": "error",
                                                           "cause": CAUSES["error"]},
                          together=options.get("ensemble", True))
    # a Kelly scenario's q(0) has one entry per joint (checked when it was read)
    joints = 2 if over == "offset" else len(scenario_data["robot"]["q0_deg"])
    return [padded(row, joints, over) for row in rows]


def run_start(scenario_data: dict, sample: dict, options: dict) -> dict:
    """Run one start of a basin by itself; its row (the start's values, seed, outcome...).

    As :func:`run_starts` runs a chunk of one.
    """
    return run_starts(scenario_data, [sample], options)[0]
