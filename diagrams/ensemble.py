"""Many runs of one loop structure in one diagram: the ensemble form.

:func:`MakeEnsembleDiagram` takes N scenarios of one loop structure -- the same kind,
robot file, elements, wiring and timing; other starts, gains, cameras' errors, noise
seeds -- and builds one diagram: the N robots as N model instances of one continuous
MultibodyPlant (``run0``, ``run1``, ...: each integrated as it would be alone, the
integrator being explicit with a fixed step), each run's own noise sources, and one
:class:`~vservo.systems.ensemble_loop.EnsembleLoop` stepping the N loops at T_c (their
fused step compiled, looped over the runs, when numba is there). :func:`simulate_ensemble`
runs it as :func:`~vservo.diagrams.runner.simulate` runs one: after every chunk of
simulated time each run still going is checked by the runner's own rule
(:func:`~vservo.diagrams.health.divergence`) and asked the caller's rule, as the runner
asks its ``stop_when``; a run that diverged, or whose law raised (a singular Jacobian) or
gave a NaN command, or whose outcome its rule decided, stops being stepped -- its torque
held at zero from then on, its log ended there -- while the others go on.
Each run's log is the :class:`~vservo.diagrams.runner.RunLog` the same run simulated
alone gives: the same columns, rows, status, health and stop reason.

Each run has a handle of its own (:attr:`EnsembleDiagram.runs`, a
:class:`~vservo.diagrams.handle.ServoDiagram` on the ensemble's diagram: its scenario,
its robot's model instance, its loop, its ports), through which the runner's rules read
it.

Every scheme with a loop of vector signals has the form: a run is an :class:`EnsembleRun`
(set-up, loop, the handle's options, its time alone), made by its kind's maker
(:data:`ENSEMBLE_KINDS`: Kelly's loop, CH's hybrid loop, and every registered scheme's
``Scheme.ensemble_run``, by default the loop its ``build`` builds). What cannot run so --
a rendered camera's image, an external target, a law the fused form refuses (a user's
Drake system with a state of its own), a scheme that builds or runs a diagram of its
own -- is refused saying why: it runs one start at a time.

One diagram serves one loop structure: :meth:`EnsembleDiagram.set_runs` gives a built
ensemble new runs (starts, gains, model and camera errors, seeds) of its structure, as a
worker running chunk after chunk of starts does; nothing is built or parsed again (the
set-ups' robot models share one plant a process, ``robot_model.robot_plant``). The runs'
loops with their constants are a parameter of the block's context, their starts and
seeds the plant's state and the noise sources' random context. What is built once and
every run of it shares (a scenario differing in it is refused, naming the difference):
the robots in the plant (place r's parameters -- a PUMA's drawn DH errors --, friction,
torque limits, gravity), the loop's elements, wiring, schedule and kernels' functions
(the compiled step, whose constants are its arguments: compiled once per structure and
type of constants, not per run), the noise sources' sizes and periods, the log and
control periods, the integrator and the duration.
"""

import dataclasses as dc
import functools
import math
import time
import types

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.geometry import CollisionFilterDeclaration
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Multiplexer

from vservo.diagrams.handle import ServoDiagram
from vservo.diagrams.health import divergence, judge
from vservo.diagrams.kelly import kelly_law, kelly_loop_of
from vservo.diagrams.loop_diagram import NOISE_INPUTS
from vservo.diagrams.loop_forms import loop_columns
from vservo.diagrams.puma_hybrid import hybrid_loop_of, load_calibration, plan_hybrid_task
from vservo.diagrams.resolve import resolve
from vservo.diagrams.runner import (
    AddLoopLoggers,
    RunLog,
    check_options,
    collected_signals,
    prepared_simulator,
    start_simulator,
    stop_reason_of,
    thinned,
    with_derived,
)
from vservo.diagrams.scene import AddRobot
from vservo.systems.ch_projection import perturb_ch_parameters
from vservo.systems.element import Instant
from vservo.systems.ensemble_loop import EnsembleLoop, Stop
from vservo.systems.image_arrival import control_step
from vservo.systems.noise import AddDraws

__all__ = ["EnsembleDiagram", "EnsembleLog", "EnsembleInterrupted", "EnsembleRun",
           "MakeEnsembleDiagram", "simulate_ensemble", "ensemble_run", "register_ensemble_kind",
           "ENSEMBLE_KINDS", "DIAGRAMS_ENSEMBLES", "kelly_ensemble_run", "hybrid_ensemble_run",
           "loop_structure"]

_ROBOT_PORTS = ("state", "net_actuation")
"""The robot's ports an ensemble's loops may read."""

ONE_AT_A_TIME = "it runs one start at a time"
"""How every refusal of a loop the ensemble cannot run ends."""


@dc.dataclass
class EnsembleRun:
    """One run of an ensemble: its set-up, its loop, how its handle names it, its time."""

    setup: object
    """The scenario resolved (:class:`~vservo.diagrams.resolve.Setup`)."""
    loop: object
    """Its loop (a :class:`~vservo.systems.loop.Loop`), as the run alone has it."""
    options: dict
    """The fields of its :class:`ServoDiagram` the loop does not give: ``camera``,
    ``sampling``, ``discretisation``, ``random_seed``, ``papers_loop`` (CH's ``plan`` and
    ``task``)."""
    duration: float
    """How long it is simulated alone (s): ``simulation.duration``, or its phases' end."""

    @functools.cached_property
    def structure(self) -> dict:
        """What every run of its ensemble has the same: aspect -> its entries (made once)."""
        return _structure(self)


def kelly_ensemble_run(scenario, outer_loop=None) -> EnsembleRun:
    """A run of Kelly's loop (:func:`~vservo.diagrams.kelly.MakeKellyDiagram`'s loop).

    ``outer_loop(setting)`` is its law (Kelly's by default), simulated for
    ``simulation.duration``.
    """
    setup, loop, options = kelly_loop_of(scenario, outer_loop or kelly_law)
    return EnsembleRun(setup, loop, options, setup.scenario.simulation.duration)


def hybrid_ensemble_run(scenario, outer_loop=None) -> EnsembleRun:
    """A run of CH's hybrid loop, steps 2-4 (:func:`~vservo.diagrams.puma_hybrid.RunHybrid`).

    Its controller's calibration is the scenario's ``hybrid.calibration_file``, or without
    one the true camera's CH parameters (CH eq. 8), with the scenario's deliberate
    ``hybrid.calibration_error`` (a calibration simulated, CH §3's step 1, is a run of its
    own); its task planned from it (:func:`plan_hybrid_task`, the handle's ``task``), and
    simulated to the task's end. ``outer_loop(setting)`` replaces CH's law.
    """
    setup = resolve(scenario)
    hybrid = setup.scenario.hybrid
    measured = load_calibration(hybrid.calibration_file) if hybrid.calibration_file else \
        setup.truth
    error = hybrid.calibration_error
    task = plan_hybrid_task(scenario, perturb_ch_parameters(measured, error.rotation_deg,
                                                            error.translation_m))
    setup, loop, options = hybrid_loop_of(scenario, task, outer_loop=outer_loop)
    return EnsembleRun(setup, loop, options, task.t_end)


DIAGRAMS_ENSEMBLES = types.MappingProxyType({"kelly": kelly_ensemble_run,
                                             "puma-hybrid": hybrid_ensemble_run})
"""The kinds whose ensemble form is the diagrams' own: Kelly's loop, CH's hybrid loop."""

ENSEMBLE_KINDS: dict = dict(DIAGRAMS_ENSEMBLES)
"""Per scenario kind, ``run_of(scenario, outer_loop)``: a run's :class:`EnsembleRun`, or
ValueError saying why it runs one start at a time (a scheme's ``ensemble_run``,
:func:`register_ensemble_kind`)."""


def register_ensemble_kind(kind: str, run_of) -> None:
    """Make ensembles of scenarios of ``kind``: ``run_of(scenario, outer_loop)``, one run.

    ``register_scheme`` registers every scheme's own (its ``ensemble_run``).
    """
    ENSEMBLE_KINDS[kind] = run_of


def ensemble_run(scenario, outer_loop=None) -> EnsembleRun:
    """The run of ``scenario`` an ensemble runs (its kind's, :data:`ENSEMBLE_KINDS`).

    ``scenario`` may be a run made already (an :class:`EnsembleRun`: a loop made
    otherwise than its kind's maker makes it, as the basin of CH's hybrid loop alone,
    simulated for ``simulation.duration``), taken as it is.

    Raises
    ------
    ValueError
        For a kind without one, a loop the ensemble cannot run (a rendered camera's
        image, an external target, a user's Drake system as law: what the fused form
        refuses), saying why: it runs one start at a time; an outer law for a run made
        already.

    """
    if isinstance(scenario, EnsembleRun):
        if outer_loop is not None:
            raise ValueError("an ensemble run made already has its law: give its scenario "
                             "to have it made with outer_loop")
        run = scenario
    else:
        kind = getattr(scenario, "kind", type(scenario).__name__)
        if kind not in ENSEMBLE_KINDS:
            raise ValueError(f"an ensemble has no form of a '{kind}' scenario (it has of "
                             f"{', '.join(ENSEMBLE_KINDS)}): {ONE_AT_A_TIME}")
        run = ENSEMBLE_KINDS[kind](scenario, outer_loop)
    loop = run.loop
    why = loop.fused_refusal()
    if why is not None:
        raise ValueError(f"an ensemble runs the fused form's loop: {why}: {ONE_AT_A_TIME}")
    unknown = [name for name in loop.inputs if name not in NOISE_INPUTS]
    if unknown:
        raise ValueError(f"an ensemble gives its loops noise draws only, this loop reads "
                         f"{', '.join(unknown)} (a rendered camera's image, an external "
                         f"target): {ONE_AT_A_TIME}")
    other = sorted(set(loop.plant) - set(_ROBOT_PORTS))
    if other:
        raise ValueError(f"an ensemble gives its loops the robot's {' and '.join(_ROBOT_PORTS)}"
                         f", this loop reads {', '.join(other)}: {ONE_AT_A_TIME}")
    return run


@dc.dataclass
class EnsembleDiagram:
    """N runs of one loop structure in one diagram (see the module docstring)."""

    diagram: object
    """The Drake Diagram."""
    scenario: object
    """Run 0's scenario: the simulation settings every run shares."""
    plant: object
    """The continuous MultibodyPlant holding every run's robot."""
    scene_graph: object
    """Its SceneGraph."""
    block: EnsembleLoop
    """The block stepping every run's loop."""
    runs: list
    """Run r's handle (a :class:`ServoDiagram` on this diagram)."""
    sources: list
    """Run r's RandomSources, in the order its random generator seeds them."""
    loggers: object
    """The loggers of the ensemble's ports (every control instant and the log period)."""
    columns: dict
    """Per logged port, run r's entries of it (an index array per run)."""
    robot_names: tuple = ()
    """The name run r's robot has in a diagram of its own (Drake's messages name it)."""
    form_note: str = ""
    """Which form runs and how (its runs now: :meth:`set_runs` says it again)."""
    structure: dict = dc.field(default_factory=dict)
    """What every run of it has the same (:meth:`set_runs` refuses another): aspect ->
    its entries."""
    robots: tuple = ()
    """Place r's robot's model instance in :attr:`plant`."""
    built_robots: list = dc.field(default_factory=list)
    """What the plant holds of place r's robot (its parameters, friction, limits)."""
    duration: float = 0.0
    """How long its runs are simulated (s): each run's time alone."""
    ports: dict = dc.field(default_factory=dict)
    """The logged ports of every run at once, by the names of :attr:`columns`."""
    alike: list = dc.field(default_factory=list)
    """The runs in groups of one loop: the same constants and models (lists of runs)."""
    bounds: object = None
    """Every run's health bounds as arrays (:class:`_Bounds`)."""

    @property
    def places(self) -> int:
        """How many runs it can run at once (:meth:`set_runs` gives at most as many)."""
        return self.block.runs

    def set_runs(self, scenarios, *, outer_loop=None) -> None:
        """Run ``scenarios`` in this diagram from now on: new starts, one build.

        Each scenario's loop is made (its constants: gains, camera models, plan); the
        loop, its start (q(0), qdot(0)) and noise seed go into the context
        :func:`simulate_ensemble` simulates (:meth:`set_initial_state`: the block's
        parameter, the plant's state, the noise sources' seeds). Nothing is built or
        parsed again: a worker running chunk after chunk of starts builds one diagram.
        Fewer scenarios than :attr:`places` leave the last places idle (their robots
        unactuated, no log).

        Parameters
        ----------
        scenarios : sequence of scenarios
            1 to :attr:`places` scenarios (or runs made already, :func:`ensemble_run`) of
            this ensemble's structure (:attr:`structure`),
            run r's robot the one built in place r (the same parameters, friction and
            limits).
        outer_loop : callable, optional
            Every run's outer law (as :func:`MakeEnsembleDiagram` takes it).

        Raises
        ------
        ValueError
            Too many scenarios or none, a scenario of another structure or another
            robot (naming the difference), or one the ensemble cannot run.

        """
        scenarios = list(scenarios)
        if not 0 < len(scenarios) <= self.places:
            more = (f": build an ensemble of {len(scenarios)} places" if scenarios else "")
            raise ValueError(f"this ensemble runs 1 to {self.places} scenarios at once, got "
                             f"{len(scenarios)}{more}")
        built = [ensemble_run(scenario, outer_loop) for scenario in scenarios]
        _require_structure(self.structure, built, "the ensemble")
        for r, run in enumerate(built):
            for aspect, text in _robot(run.setup).items():
                if text != self.built_robots[r][aspect]:
                    raise ValueError(f"run {r}'s robot is not the one built in its place: its "
                                     f"{aspect} is {text}, the built one's "
                                     f"{self.built_robots[r][aspect]} (the plant's robots are "
                                     "built once): build an ensemble of it")
        self._take(built)

    def _take(self, built: list) -> None:
        """Make ``built``'s runs this ensemble's: their handles, its scenario."""
        self.scenario = built[0].setup.scenario
        self.form_note = (f"ensemble form: {len(built)} runs, their robots in one plant and "
                          f"their loops in one block, {self.block.compiled_note}")
        self.runs = [_run_handle(self, r, run) for r, run in enumerate(built)]
        self.alike = _alike([run.loop for run in built])
        self.bounds = _Bounds.of(self)

    def set_initial_state(self, context) -> None:
        """Put every run of the root ``context`` at its start; run the blocks' starts.

        Run r's loop goes to its place in the block (a parameter of the context), its
        noise sources are seeded from its own seed as its diagram alone seeds them (one
        generator, in their order), its robot put at q(0), qdot(0), its loop's state at
        its start (an idle place's robot at rest at q = 0); then the initialization
        events (every loop's start).
        """
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        for r, robot in enumerate(self.robots):
            run = self.runs[r] if r < len(self.runs) else None
            if run is not None and run.random_seed is not None:
                generator = RandomGenerator(run.random_seed)
                for source in self.sources[r]:
                    source.SetRandomContext(source.GetMyMutableContextFromRoot(context),
                                            generator)
            n = self.plant.num_positions(robot)
            self.plant.SetPositions(plant_context, robot, np.zeros(n) if run is None else
                                    run.initial_positions)
            self.plant.SetVelocities(plant_context, robot, np.zeros(self.plant.num_velocities(
                robot)) if run is None else run.initial_velocities)
        block_context = self.block_context(context)
        self.block.set_loops(block_context, [run.loop for run in self.runs])
        self.block.reset(block_context, len(self.runs))
        self.diagram.ExecuteInitializationEvents(context)

    def block_context(self, context):
        """The ensemble block's context, from the root ``context``."""
        return self.block.GetMyMutableContextFromRoot(context)

    def running(self, context) -> list[int]:
        """The runs still going in the root ``context``."""
        return self.block.running(self.block_context(context))

    def signals_now(self, context, runs, names) -> dict[int, dict]:
        """Run r's current values of its logged signals ``names``, for each r of ``runs``.

        As each run's handle gives them (:meth:`ServoDiagram.signals_now`), with the
        ports evaluated once for every run and each group of :attr:`alike` runs' signals
        computed at once, its rows stacked.
        """
        whole = {name: port.Eval(port.get_system().GetMyContextFromRoot(context))
                 for name, port in self.ports.items()}
        wanted, out = set(runs), {}
        for group in self.alike:
            members = [r for r in group if r in wanted]
            if not members:
                continue
            stacked = {"time": np.full(len(members), context.get_time()),
                       **{name: whole[name][np.stack([index[r] for r in members])]
                          for name, index in self.columns.items()}}
            derived = self.runs[members[0]].derive(stacked, names)
            out.update({r: {name: derived[name][k] for name in names}
                        for k, r in enumerate(members)})
        return out

    def run_signals(self, raw: dict, run: int) -> dict:
        """Run ``run``'s entries of the ensemble's logged ports (``raw``: by port)."""
        out = {"time": raw["time"]}
        out.update({name: raw[name][:, index[run]] for name, index in self.columns.items()})
        return out


@dc.dataclass
class EnsembleLog:
    """The logs of an ensemble's runs: ``log[r]`` is run r's :class:`RunLog`."""

    runs: list
    """Run r's log, as :func:`~vservo.diagrams.runner.simulate` gives the run alone."""
    wall_time_s: float
    """Wall-clock time of the whole ensemble's simulation (s)."""

    def __len__(self) -> int:
        return len(self.runs)

    def __getitem__(self, run: int) -> RunLog:
        return self.runs[run]


class EnsembleInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped :func:`simulate_ensemble`: ``log`` holds every run up to there."""

    def __init__(self, log: EnsembleLog):
        super().__init__("the ensemble was interrupted; its runs' logs up to there are this "
                         "exception's log")
        self.log = log


def MakeEnsembleDiagram(scenarios, *, outer_loop=None,
                        compiled: bool | None = None) -> EnsembleDiagram:
    """One diagram running the loops of ``scenarios`` at once, and its handle.

    Parameters
    ----------
    scenarios : sequence of scenarios
        N scenarios of one loop structure (the same kind, robot file, elements,
        wiring, timing and simulation settings), each with its own start, constants
        and seed: of any kind that has an ensemble form (:data:`ENSEMBLE_KINDS`: Kelly's
        loop, CH's hybrid loop, a scheme's own loop); or their runs made already
        (:func:`ensemble_run`).
    outer_loop : callable, optional
        ``outer_loop(setting)``: every run's outer law, an
        :class:`~vservo.systems.element.Element` (as :func:`MakeKellyDiagram
        <vservo.diagrams.kelly.MakeKellyDiagram>` takes it); the scheme's own by default.
    compiled : bool, optional
        Run the loops' step compiled (numba); by default when numba is installed. The
        handle's ``form_note`` says whether it does, and why not.

    Returns
    -------
    EnsembleDiagram

    Raises
    ------
    ValueError
        For no scenario, scenarios of different loop structures (naming what differs),
        or a loop the ensemble cannot run (a rendered camera, an external target, one
        the fused form refuses), saying why (:func:`ensemble_run`).

    """
    scenarios = list(scenarios)
    if not scenarios:
        raise ValueError("an ensemble needs at least one scenario")
    built = [ensemble_run(scenario, outer_loop) for scenario in scenarios]
    structure = built[0].structure
    _require_structure(structure, built[1:], "run 0", first=1)
    loops = [run.loop for run in built]
    builder = DiagramBuilder()
    plant, scene_graph, robots, names = _add_plant(builder, built)
    whole = _robot_ports(plant, robots)
    block = builder.AddSystem(EnsembleLoop(
        loops, plant={name: (whole[name][0].size(), whole[name][1]) for name in loops[0].plant},
        actuation_index=whole["net_actuation"][1], actuators=plant.num_actuators(),
        compiled=_numba_installed() if compiled is None else compiled))
    block.set_name("ensemble")
    for name in loops[0].plant:
        builder.Connect(whole[name][0], block.plant_input(name))
    builder.Connect(block.actuation_output, plant.get_actuation_input_port())
    sources, draws = _add_draws(builder, built, block)
    logged, columns = _logged(block, whole, draws, loops)
    loggers = AddLoopLoggers(builder, logged, built[0].setup.scenario)
    diagram = builder.Build()
    diagram.set_name("ensemble")
    ensemble = EnsembleDiagram(diagram=diagram, scenario=built[0].setup.scenario, plant=plant,
                               scene_graph=scene_graph, block=block, runs=[], sources=sources,
                               loggers=loggers, columns=columns, robot_names=names,
                               structure=structure, robots=robots,
                               built_robots=[_robot(run.setup) for run in built],
                               duration=built[0].duration, ports=logged)
    ensemble._take(built)
    return ensemble


def _add_plant(builder, built: list) -> tuple:
    """(plant, scene graph, robots, their names alone): every run's robot in one plant."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    plant.set_name("plant")
    robots, names = zip(*(_add_robot(plant, run.setup, r) for r, run in enumerate(built)),
                        strict=True)
    plant.Finalize()
    _keep_apart(plant, scene_graph, robots)
    return plant, scene_graph, robots, names


def _robot_ports(plant, robots) -> dict:
    """Per robot port (``state``, ``net_actuation``): the plant's whole port, where each run's.

    Each run's entries sit in it: an (N, size) array; the actuation input's are the net
    actuation's.
    """
    state = np.array([_state_index(plant, robot) for robot in robots])
    actuation = np.array([plant.GetActuationFromArray(robot, np.arange(plant.num_actuators()))
                          for robot in robots], dtype=np.int64)
    return {"state": (plant.get_state_output_port(), state),
            "net_actuation": (plant.get_net_actuation_output_port(), actuation)}


def _logged(block, whole: dict, draws: dict, loops: list) -> tuple[dict, dict]:
    """(the ports the ensemble logs, by the fused form's names; per port, each run's entries).

    The names are :func:`~vservo.diagrams.loop_forms.fused_raw_ports`': a run's entries of
    them are what its fused diagram alone logs.
    """
    logged = {"controller_state": block.state_output,
              **{f"plant_{name}": port for name, (port, _) in whole.items()},
              **{f"input_{name}": port for name, port in draws.items()}}
    size, runs = len(loops[0].labels()), range(len(loops))
    columns = {"controller_state": [np.arange(r * size, (r + 1) * size) for r in runs],
               **{f"plant_{name}": list(index) for name, (_, index) in whole.items()},
               **{f"input_{name}": [np.arange(r * n, (r + 1) * n) for r in runs]
                  for name, n in loops[0].inputs.items()}}
    return logged, columns


def _numba_installed() -> bool:
    import importlib.util

    return importlib.util.find_spec("numba") is not None


def loop_structure(scenario, outer_loop=None) -> tuple:
    """What the run of ``scenario`` shares with every run of its ensemble, hashable.

    Scenarios of one value are of one loop structure (:attr:`EnsembleDiagram.structure`):
    one ensemble can run them. Raises :func:`ensemble_run`'s ValueError for a scenario
    no ensemble runs.
    """
    return tuple(ensemble_run(scenario, outer_loop).structure.items())


def _alike(loops: list) -> list[list[int]]:
    """The places of ``loops`` in groups of one loop: equal constants, the same models."""
    programs = [loop.program(float) for loop in loops]
    groups = []
    for r, program in enumerate(programs):
        group = next((g for g in groups if _same_program(programs[g[0]], program)), None)
        if group is None:
            groups.append([r])
        else:
            group.append(r)
    return groups


def _same_program(a, b) -> bool:
    """Whether two programs of one structure compute the same: constants and models."""
    return (all(x is y for x, y in zip(a.models, b.models, strict=True))
            and all(_same(k.params, j.params) for k, j in zip(a.kernels, b.kernels,
                                                               strict=True)))


def _same(a, b) -> bool:
    """Whether two kernels' constants are equal (arrays entry by entry, NaN unequal)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
                and a.shape == b.shape and a.dtype == b.dtype and bool(np.all(a == b)))
    if isinstance(a, tuple | list):
        return (type(a) is type(b) and len(a) == len(b)
                and all(_same(x, y) for x, y in zip(a, b, strict=True)))
    try:
        return type(a) is type(b) and bool(a == b)
    except (TypeError, ValueError):   # a constant that has no plain equality
        return False


def _structure(run: EnsembleRun) -> dict:
    """What must be the same in every run of an ensemble: aspect -> its entries."""
    setup, loop, options = run.setup, run.loop, run.options
    scenario, simulation = setup.scenario, setup.scenario.simulation
    params = setup.params
    return {
        "kind": (scenario.kind,),
        "robot file": (getattr(params, "urdf", None) or getattr(params, "path", ""),),
        "joints": (str(setup.controller_model.n),),
        "camera, sampling and discretisation": (options["camera"], options["sampling"],
                                                options["discretisation"]),
        "control period T_c": (f"{loop.T_c:g} s",),
        "integrator": (repr(simulation.simulator),),
        "log period": (f"{simulation.log_period:g} s",),
        "duration": (f"{run.duration:g} s",),
        "elements": tuple(_element_text(e) for e in loop.elements),
        "wiring": tuple(f"{e.name}.{port.name} <- {source}" for e, row
                        in zip(loop.elements, loop.sources, strict=True)
                        for port, source in zip(e.inputs, row, strict=True)),
        "exported signals": tuple(f"{name} <- {source}" for name, source in
                                  loop.exports.items()),
        "loop inputs": tuple(f"{name} ({size})" for name, size in loop.inputs.items()),
        "kernels": tuple(_kernel_text(e.name, k) for e, k
                         in zip(loop.elements, loop.kernels(float), strict=True)),
        "schedule": tuple(str(loop.schedule).splitlines()),
    }


def _element_text(element) -> str:
    """An element's name, ports and state, as the structure compares them."""
    ports = ", ".join(f"{p.name}[{p.size}]" for p in element.inputs)
    outputs = ", ".join(f"{p.name}[{p.size}]" for p in element.outputs)
    return (f"{element.name}({ports}) -> ({outputs}), state [{', '.join(element.state)}] "
            f"{element.rate}, direct [{', '.join(sorted(element.direct))}]"
            + (", timed" if element.timed else ""))


def _kernel_text(name: str, kernel) -> str:
    """A kernel's type and functions, as the structure compares them."""
    functions = getattr(kernel, "functions", {})
    named = ", ".join(f"{kind} {f.__module__}.{f.__qualname__}"
                      for kind, f in functions.items() if f is not None)
    return f"{name}: {type(kernel).__name__}" + (f" ({named})" if named else "")


def _require_structure(structure: dict, built: list, whose: str, first: int = 0) -> None:
    """Raise ValueError, naming the first difference, unless every run has ``structure``.

    ``whose`` names the structure's owner in the message (``run 0``); the runs are
    numbered from ``first``.
    """
    for r, run in enumerate(built, start=first):
        for aspect, entries in run.structure.items():
            if entries != structure[aspect]:
                mine, theirs = next(((a, b) for a, b in zip(entries + ("nothing",),
                                                            structure[aspect] + ("nothing",),
                                                            strict=False) if a != b))
                raise ValueError(f"an ensemble runs one loop structure: run {r} differs from "
                                 f"{whose} in its {aspect}: '{mine}' where {whose} has "
                                 f"'{theirs}'")


def _robot(setup) -> dict:
    """What the plant holds of a run's robot (:func:`AddRobot`'s inputs): aspect -> text."""
    robot = setup.scenario.robot
    return {"parameters": repr(setup.params), "viscous friction": str(robot.viscous_friction),
            "torque limits": str(robot.torque_limits),
            "Coulomb friction": f"{robot.coulomb_friction} ({robot.coulomb_velocity:g} rad/s)"}


def _add_robot(plant, setup, run: int) -> tuple:
    """Add run ``run``'s robot to the unfinalised ``plant``, named ``run<run>``.

    Returns its model instance and the name it has alone.
    """
    gravity = None if run == 0 else plant.gravity_field().gravity_vector().copy()
    robot = AddRobot(plant, setup)
    name = plant.GetModelInstanceName(robot)
    plant.RenameModelInstance(robot, f"run{run}")
    now = plant.gravity_field().gravity_vector()
    if gravity is not None and not np.array_equal(gravity, now):
        raise ValueError(f"an ensemble's robots share one gravity: run {run}'s is {list(now)}, "
                         f"run 0's {list(gravity)}")
    return robot, name


def _keep_apart(plant, scene_graph, robots: list) -> None:
    """Exclude contact between different runs' robots (each run's own is kept)."""
    if plant.num_collision_geometries() == 0:
        return
    bodies = [[plant.get_body(b) for b in plant.GetBodyIndices(robot)] for robot in robots]
    manager = scene_graph.collision_filter_manager()
    for r in range(len(robots) - 1):
        later = plant.CollectRegisteredGeometries([b for own in bodies[r + 1:] for b in own])
        manager.Apply(CollisionFilterDeclaration().ExcludeBetween(
            plant.CollectRegisteredGeometries(bodies[r]), later))


def _state_index(plant, robot) -> np.ndarray:
    """Where the robot's [q, v] sits in the plant's whole state."""
    nq = plant.num_positions()
    q = plant.GetPositionsFromArray(robot, np.arange(nq, dtype=float))
    v = plant.GetVelocitiesFromArray(robot, np.arange(plant.num_velocities(), dtype=float))
    return np.concatenate([q, nq + v]).astype(np.int64)


def _add_draws(builder, built: list, block) -> tuple[list, dict]:
    """Every run's noise sources, multiplexed into the block's inputs.

    Returns (per run, its sources in the order they are seeded; per loop input, the
    multiplexed draws' port).
    """
    names = [name for name in NOISE_INPUTS if name in built[0].loop.inputs]
    sources, ports = [[] for _ in built], {}
    for name in names:
        period, _ = NOISE_INPUTS[name]
        size = built[0].loop.inputs[name]
        mux = builder.AddSystem(Multiplexer([size] * len(built)))
        mux.set_name(f"{name} of every run")
        for r, run in enumerate(built):
            draws = AddDraws(builder, size, getattr(run.setup.scenario.timing, period),
                             name=f"run{r} {name}")
            sources[r].append(draws.get_system())
            builder.Connect(draws, mux.get_input_port(r))
        builder.Connect(mux.get_output_port(), block.loop_input(name))
        ports[name] = mux.get_output_port()
    return sources, ports


def _run_handle(ensemble: "EnsembleDiagram", r: int, run: EnsembleRun) -> ServoDiagram:
    """Run ``r``'s handle on the ensemble's diagram: its scenario, robot, loop and ports."""
    setup, loop, options = run.setup, run.loop, run.options
    plant, block, robot = ensemble.plant, ensemble.block, ensemble.robots[r]
    exported = {"controller_state": block.run_state_output(r),
                "plant_state": plant.get_state_output_port(robot),
                "plant_net_actuation": plant.get_net_actuation_output_port(robot)}
    exported.update({f"input_{name}": source.get_output_port()
                     for name, source in zip([n for n in NOISE_INPUTS if n in loop.inputs],
                                             ensemble.sources[r], strict=True)})
    return ServoDiagram(
        diagram=ensemble.diagram, scenario=setup.scenario, setup=setup, plant=plant,
        scene_graph=ensemble.scene_graph, params=setup.params, loop=loop, loggers=None,
        exported=exported, form="ensemble", form_note=ensemble.form_note, fused_block=block,
        robot=robot, derive=lambda raw, names=None: loop_columns(loop, raw, names), **options)


def simulate_ensemble(ensemble: EnsembleDiagram, duration: float | None = None, *,
                      chunk: float = 0.1, stop_when: list | None = None) -> EnsembleLog:
    """Simulate every run of ``ensemble`` for ``duration`` s; each run's log.

    As :func:`~vservo.diagrams.runner.simulate` simulates one run: from every run's
    start, in chunks of ``chunk`` s of simulated time, after each of which every run
    still going is checked for divergence (:func:`~vservo.diagrams.health.divergence`),
    and then, but after the last chunk, each run still going is asked its rule
    (``stop_when``). A run that diverged, or whose start or step raised, or whose
    command was NaN, or that its rule decided, stops there (its torque zero from then
    on); the simulation ends when every run has stopped or at ``duration`` (the runs'
    time alone by default, :attr:`EnsembleDiagram.duration`: ``simulation.duration``,
    CH's task's end).

    Parameters
    ----------
    ensemble : EnsembleDiagram
        The runs (:meth:`EnsembleDiagram.set_runs`).
    duration : float, optional
        Simulated time to reach (s).
    chunk : float
        Simulated time between two checks (s).
    stop_when : list, optional
        Per run, the runner's ``stop_when`` rule or None: ``stop_when(handle, context,
        control)``, asked as :func:`~vservo.diagrams.runner.simulate` asks it, with run
        r's handle, the root context and ``control()``, run r's control log so far (made
        only when asked); the name of a rule stops the run there (``RunLog.stop_rule``).

    Returns
    -------
    EnsembleLog
        Run r's :class:`RunLog` is the one the run gives simulated alone (its
        ``wall_time_s`` its share of the ensemble's).

    Raises
    ------
    EnsembleInterrupted
        Ctrl-C stopped it (a KeyboardInterrupt): its ``log`` is every run up to there.
    ValueError
        An option without meaning (as :func:`~vservo.diagrams.runner.simulate`), or
        ``stop_when`` not one entry per run.

    """
    simulation = ensemble.scenario.simulation
    duration = ensemble.duration if duration is None else duration
    check_options(duration, chunk, 0.0, simulation.log_period)
    if stop_when is not None and len(stop_when) != len(ensemble.runs):
        raise ValueError(f"simulate_ensemble: stop_when has {len(stop_when)} entries for "
                         f"{len(ensemble.runs)} runs (one rule or None per run)")
    simulator = prepared_simulator(ensemble)
    context = simulator.get_mutable_context()
    verdicts, decided, interrupted = {}, {}, False
    start = time.perf_counter()
    try:
        start_simulator(ensemble, simulator)
        steps = max(1, int(np.ceil(duration / chunk - 1e-9))) if duration > 0 else 0
        for k in range(1, steps + 1):
            t = duration if k == steps else k * chunk
            simulator.AdvanceTo(t)
            for r in _suspects(ensemble, context, ensemble.running(context)):
                why = divergence(ensemble.runs[r], context)
                if why is not None:
                    verdicts[r] = f"diverged at t = {t:.3f} s: {why}"
                    ensemble.block.stop(ensemble.block_context(context), r)
            if stop_when is not None and k < steps:
                decided.update(_decided(ensemble, context, stop_when))
            if not ensemble.running(context):
                break
    except KeyboardInterrupt:
        interrupted = True
        for r in ensemble.running(context):
            verdicts[r] = f"interrupted at t = {context.get_time():.3f} s"
            ensemble.block.stop(ensemble.block_context(context), r)
    wall = time.perf_counter() - start
    log = EnsembleLog(runs=_run_logs(ensemble, context, verdicts, decided, duration, wall),
                      wall_time_s=wall)
    if interrupted:
        raise EnsembleInterrupted(log) from None
    return log


IMAGE_SLACK = 1e-9
"""The relative distance to the health's bound on the marker's image error within which a
run is checked by :func:`~vservo.diagrams.health.divergence` itself (:func:`_suspects`:
an image computed for several runs at once may differ from the run's own by rounding)."""


def _suspects(ensemble: EnsembleDiagram, context, going: list[int]) -> list[int]:
    """The runs of ``going`` that may have diverged now; :func:`divergence` clears the rest.

    Checked for every run at once, as :func:`~vservo.diagrams.health.divergence` checks
    one: the state finite, each joint within its limits and their margin and below the
    speed bound, and the marker's true image within the health's distance of the target
    (the runs' images computed at once, :meth:`EnsembleDiagram.signals_now`; one within
    :data:`IMAGE_SLACK` of the bound is a suspect too). Each suspect is then judged by
    :func:`divergence`, whose words its stop reason has.
    """
    if not going:
        return []
    b, going = ensemble.bounds, np.asarray(going)
    x = ensemble.plant.get_state_output_port().Eval(
        ensemble.plant.GetMyContextFromRoot(context))[b.state[going]]
    n = x.shape[1] // 2
    q, v = x[:, :n], x[:, n:]
    clear = (np.all(np.isfinite(x), axis=1) & np.all(b.lower[going] <= q, axis=1)
             & np.all(q <= b.upper[going], axis=1)
             & np.all(np.abs(v) <= b.speed[going, np.newaxis], axis=1))
    suspects = set(going[~clear].tolist())
    imaged = going[clear & b.imaged[going]].tolist()
    for r, now in ensemble.signals_now(context, imaged, ["target", "feature_true"]).items():
        error = float(np.linalg.norm(now["target"][:2] - now["feature_true"]))
        if not error <= b.image[r] * (1 - IMAGE_SLACK):
            suspects.add(r)
    return sorted(suspects)


@dc.dataclass(frozen=True)
class _Bounds:
    """Every run's health bounds, as :func:`~vservo.diagrams.health.divergence` has them."""

    state: np.ndarray
    """Run r's entries of the plant's whole state (N, 2n)."""
    lower: np.ndarray
    """Its joints' lower limits less the margin (N, n; rad)."""
    upper: np.ndarray
    """Its joints' upper limits plus the margin (N, n; rad)."""
    speed: np.ndarray
    """Its joints' speed bound (N; rad/s)."""
    image: np.ndarray
    """Its marker's image error bound (N; px)."""
    imaged: np.ndarray
    """Whether its loop has a target and the marker's true image (N; bool)."""

    @classmethod
    def of(cls, ensemble: "EnsembleDiagram") -> "_Bounds":
        """The bounds of ``ensemble``'s runs."""
        runs = ensemble.runs
        health = [run.scenario.simulation.health for run in runs]
        margin = np.array([[math.radians(h.joint_limit_margin_deg)] for h in health])
        limits = [run.params.joint_limits for run in runs]
        return cls(state=np.stack(ensemble.columns["plant_state"][:len(runs)]),
                   lower=np.array([lo for lo, _ in limits], float) - margin,
                   upper=np.array([hi for _, hi in limits], float) + margin,
                   speed=np.array([h.max_joint_speed for h in health], float),
                   image=np.array([h.max_feature_error_px for h in health], float),
                   imaged=np.array(["target" in run.outputs for run in runs]))


def _decided(ensemble: EnsembleDiagram, context, rules: list) -> dict:
    """The runs still going that their rule decides now, stopped there: run -> rule's name.

    Run r's rule is ``rules[r]`` (None: none); its ``control()`` is its control log so
    far, every run's made from the loggers once, when a rule first asks.
    """
    raw, decided = {}, {}

    def control(r: int) -> dict:
        if not raw:
            raw.update(collected_signals(ensemble.loggers.control, context))
        return with_derived(ensemble.runs[r], ensemble.run_signals(raw, r))

    for r in ensemble.running(context):
        rule = rules[r]
        name = None if rule is None else rule(ensemble.runs[r], context,
                                              lambda r=r: control(r))
        if name is not None:
            ensemble.block.stop(ensemble.block_context(context), r)
            decided[r] = name
    return decided


def _run_logs(ensemble: EnsembleDiagram, context, verdicts: dict, decided: dict,
              duration: float, wall: float) -> list[RunLog]:
    """Every run's log from the ensemble's loggers at the end (``context``).

    ``verdicts``: run -> why it stopped (diverged, interrupted); ``decided``: run -> the
    rule that stopped it, its outcome decided.
    """
    loggers = ensemble.loggers
    control = collected_signals(loggers.control, context)
    period = None if loggers.log is None else collected_signals(loggers.log, context)
    stops = ensemble.block.stops(ensemble.block_context(context))[:len(ensemble.runs)]
    logs = []
    for r, (cause, stopped_at) in enumerate(stops):
        run = ensemble.runs[r]
        raw = ensemble.run_signals(control, r)
        reason = verdicts.get(r) or (None if cause == Stop.RUNNING or r in decided else
                                     _explained(run, ensemble.robot_names[r], cause,
                                                stopped_at, raw))
        until = None if cause == Stop.RUNNING else stopped_at
        signals = with_derived(run, _until(raw, until, cause))
        shown = (thinned(signals, loggers.every) if period is None else
                 with_derived(run, _until(ensemble.run_signals(period, r), until, cause)))
        status, health = judge(run, signals, reason)
        logs.append(RunLog(
            signals=shown, duration_s=float(context.get_time() if until is None else until),
            requested_s=duration, wall_time_s=wall / len(stops), stop_reason=reason,
            stop_rule=decided.get(r), status=status, health=health, control=signals))
    return logs


def _until(signals: dict, t: float | None, cause: Stop) -> dict:
    """A run's logged rows up to its stop at ``t`` (None: all; its start raised: none)."""
    if t is None:
        return signals
    count = 0 if cause == Stop.START else int(np.searchsorted(signals["time"], t, "right"))
    return {name: value[:count] for name, value in signals.items()}


def _explained(run: ServoDiagram, robot: str, cause: Stop, t: float, raw: dict) -> str:
    """Why the block stopped ``run`` at ``t``, in the runner's words.

    A run whose start or step raised is started, or stepped, again in Python from its
    logged values at ``t`` (what the block read there) to have what it raised.
    """
    if cause == Stop.NAN:   # alone, the plant refuses it, in the words of Drake's check
        return (f"diverged at t = {t:.3f} s: Actuation input port for model instance "
                f"{robot} contains NaN.")
    loop = run.loop
    program = loop.program(float)
    row = int(np.searchsorted(raw["time"], t))
    x = raw["controller_state"][row].tolist()
    plant = {name: raw[f"plant_{name}"][row].tolist() for name in loop.plant}
    inputs = {name: raw[f"input_{name}"][row].tolist() for name in loop.inputs}
    scratch = program.offline_scratch
    try:
        if cause == Stop.START:
            program.start(Instant(t, 0), program.states(x), plant, inputs, scratch)
        else:
            program.update(Instant(t, control_step(t, loop.T_c)), x, plant, inputs, scratch)
    except Exception as error:   # what the run's step raised in the ensemble
        return stop_reason_of(error, t)
    return (f"failed at t = {t:.3f} s: its compiled step raised, and not when run again in "
            "Python")
