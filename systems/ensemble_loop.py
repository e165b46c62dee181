"""N runs of one loop in one block: the controller of the ensemble form.

A basin, a sweep or a Monte-Carlo runs the same loop many times, from other starts, with
other constants and other noise. In pydrake a simulated step costs mostly the Python
that runs in it, so the ensemble form runs N such runs at once: their robots in one
MultibodyPlant (:mod:`vservo.diagrams.ensemble`), their loops in this one block. At each
control instant it does for every run still going what the fused block
(:class:`~vservo.systems.fused_loop.FusedLoop`) does for one -- the same schedule
(:attr:`Loop.schedule <vservo.systems.loop.Loop.schedule>`), each run's own kernels,
constants and state -- in one call: the fused step compiled by numba, looped over the
runs in compiled code (:mod:`~vservo.systems.compiled_step`), or each run's Python step.

A run whose start or step raises (a singular Jacobian), or whose command is NaN (which
the plant refuses, for every run), stops there: its actuation is zero from then on and
its state is no longer updated; the others go on as they would alone. The caller stops
a run the same way (:meth:`stop`: a run its own rule says has diverged). When each run
stopped, and what stopped it, is in the block's state (:meth:`stops`).

Which runs it runs -- their loops, with their constants -- is a parameter of its context
(:meth:`EnsembleLoop.set_loops`; those it was built with by default): one block, one
diagram, runs chunk after chunk of starts. Its state: every run's fused state one after
another (``controller_state``, run r at
``[r n, (r + 1) n)``, :meth:`Loop.labels <vservo.systems.loop.Loop.labels>`), the robots'
actuation in the plant's order, and per run its stop (time, :class:`Stop`).
"""

import enum
import hashlib
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    AbstractParameterIndex,
    BasicVector,
    LeafSystem,
    ValueProducer,
)

from vservo.systems.compiled_step import (
    code_digest,
    compile_kept,
    compile_refusal,
    compiled_step,
    kept_function,
)
from vservo.systems.element import Instant
from vservo.systems.image_arrival import control_step

__all__ = ["Stop", "EnsembleLoop", "ensemble_source"]


class Stop(enum.IntEnum):
    """What stopped a run of an ensemble (:meth:`EnsembleLoop.stops`)."""

    RUNNING = 0
    """Not stopped."""
    START = 1
    """Its start raised (at t = 0, before the first instant)."""
    STEP = 2
    """Its step at a control instant raised."""
    NAN = 3
    """Its step gave a command that is NaN (the plant refuses it: a run alone stops there)."""
    CALLER = 4
    """The caller stopped it (:meth:`EnsembleLoop.stop`)."""
    IDLE = 5
    """No run takes this place now (:meth:`EnsembleLoop.set_loops` gave fewer loops)."""


class EnsembleLoop(LeafSystem):
    """N runs of one loop in one block (see the module docstring).

    .. pydrake_system::

        name: EnsembleLoop
        input_ports:
        - plant_state (and any other robot port the loops read, plant_NAME: the plant's)
        - (the loops' inputs, by name: every run's, one after another)
        output_ports:
        - actuation
        - controller_state
        - controller_state_0 ... controller_state_{N-1}

    ``actuation`` is the plant's whole actuation input; ``controller_state`` every run's
    fused state, ``controller_state_r`` run r's alone.
    """

    def __init__(self, loops, *, plant: dict, actuation_index, actuators: int,
                 compiled: bool = True):
        """The block of ``loops``, one :class:`~vservo.systems.loop.Loop` per run.

        Parameters
        ----------
        loops : sequence of Loop
            The runs' loops: one structure (the same elements, wiring and schedule),
            each with its own constants and initial state.
        plant : dict
            Per robot port a loop reads (``state``): (the size of the plant's whole
            port, an (N, size) array of where run r's values sit in it).
        actuation_index : array-like
            (N, size): where run r's actuation goes in the plant's actuation input.
        actuators : int
            The size of the plant's actuation input.
        compiled : bool
            Run the compiled step where it can (:attr:`compiled_note` says whether).

        """
        LeafSystem.__init__(self)
        self.loops = tuple(loops)
        first = self.loops[0]
        self._check(self.loops, first)
        images = [name for name, size in first.inputs.items() if not size]
        if images:
            raise ValueError(f"EnsembleLoop: the loop reads the image {', '.join(images)}: "
                             "an ensemble runs loops of vector signals")
        self.runs, self.T_c = len(self.loops), first.T_c
        self._size = len(first.labels())
        self._plant_index = {name: np.asarray(index, dtype=np.int64)
                             for name, (_, index) in plant.items()}
        self._actuation_index = np.asarray(actuation_index, dtype=np.int64)
        self._plant = {name: self.DeclareVectorInputPort(f"plant_{name}", size)
                       for name, (size, _) in plant.items()}
        self._inputs = {name: self.DeclareVectorInputPort(name, self.runs * size)
                        for name, size in first.inputs.items()}
        initial = [v for loop in self.loops for v in _initial(loop, self._size)]
        self._x = self.DeclareDiscreteState(BasicVector(np.array(initial, dtype=float)))
        self._u = self.DeclareDiscreteState(BasicVector(np.zeros(actuators)))
        self._stops = self.DeclareDiscreteState(BasicVector(
            np.concatenate([np.full(self.runs, np.inf), np.zeros(self.runs)])))
        self._plant_lists = {name: index.tolist() for name, index in self._plant_index.items()}
        self._plant_read = first.program(float).plant_read
        self.DeclarePeriodicDiscreteUpdateEvent(self.T_c, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._start)
        self.actuation_output = self.DeclareStateOutputPort("actuation", self._u)
        self.state_output = self.DeclareStateOutputPort("controller_state", self._x)
        self._run_outputs = [self.DeclareVectorOutputPort(
            f"controller_state_{r}", self._size,
            lambda context, output, r=r: output.SetFromVector(self._run_state(context, r)),
            {self.xd_ticket()}) for r in range(self.runs)]
        self._step, self.compiled_note = None, "its steps in Python"
        if compiled:
            self._step, why = _CompiledEnsemble.make(self)
            self.compiled_note = ("its step compiled (numba)" if why is None
                                  else f"its steps in Python: {why}")
        built = _Runs(self, self.loops)
        self._runs = self.DeclareAbstractParameter(AbstractValue.Make(built))
        self._scratch = None if not any(p.models for p in built.programs) else \
            self.DeclareCacheEntry("scratch contexts", ValueProducer(
                allocate=lambda: AbstractValue.Make([]),
                calc=lambda context, value: value.set_value(self.runs_of(context).scratch())),
                prerequisites_of_calc={self.abstract_parameter_ticket(
                    AbstractParameterIndex(self._runs))})

    @staticmethod
    def _check(loops, first) -> None:
        """Raise ValueError unless every loop of ``loops`` has ``first``'s structure."""
        for r, loop in enumerate(loops):
            why = loop.fused_refusal()
            if why is not None:
                raise ValueError(why)
            if loop.labels() != first.labels() or str(loop.schedule) != str(first.schedule):
                raise ValueError(f"EnsembleLoop: run {r}'s loop is not run 0's (its state or "
                                 "its schedule differs): an ensemble runs one loop structure")

    def runs_of(self, context) -> "_Runs":
        """The runs the block's ``context`` runs: their loops, programs and constants."""
        return context.get_abstract_parameter(self._runs).get_value()

    def set_loops(self, context, loops) -> None:
        """Run ``loops`` in the first ``len(loops)`` places of the block's ``context``.

        Each a :class:`~vservo.systems.loop.Loop` of the block's structure (its state and
        schedule), with constants and initial state of its own: a parameter of the
        context (the block's loops, those it was built with, by default); the places
        after them keep theirs, idle once :meth:`reset`. A compiled step stays compiled:
        the constants are its arguments.
        """
        loops = tuple(loops)
        if not 0 < len(loops) <= self.runs:
            raise ValueError(f"EnsembleLoop: {len(loops)} loops for a block of {self.runs} "
                             f"places: give 1 to {self.runs}")
        self._check(loops, self.loops[0])
        kept = self.runs_of(context).loops
        context.get_mutable_abstract_parameter(self._runs).set_value(
            _Runs(self, loops + kept[len(loops):]))

    def reset(self, context, active: int | None = None) -> None:
        """Put the block's ``context`` before every run's start: its loops' initial states.

        Zero actuation, the first ``active`` places running (every place by default),
        the others idle (:attr:`Stop.IDLE`: never stepped, their robot unactuated).
        """
        active = self.runs if active is None else active
        initial = [v for loop in self.runs_of(context).loops for v in _initial(loop, self._size)]
        stops = np.concatenate([np.full(self.runs, np.inf), np.zeros(self.runs)])
        stops[active:self.runs] = 0.0
        stops[self.runs + active:] = Stop.IDLE
        context.SetDiscreteState(self._x, np.array(initial, dtype=float))
        context.SetDiscreteState(self._u, np.zeros(self.actuation_output.size()))
        context.SetDiscreteState(self._stops, stops)

    def plant_input(self, name: str = "state"):
        """The input port of the robot's port ``name`` (the plant's whole port)."""
        return self._plant[name]

    def loop_input(self, name: str):
        """The input port of the loops' input ``name`` (every run's, one after another)."""
        return self._inputs[name]

    def run_state_output(self, run: int):
        """The output port of run ``run``'s fused state."""
        return self._run_outputs[run]

    def _run_state(self, context, run: int) -> np.ndarray:
        x = context.get_discrete_state(self._x).get_value()
        return x[run * self._size:(run + 1) * self._size]

    def stops(self, context) -> list[tuple[Stop, float | None]]:
        """Per run, what stopped it and when (``(Stop.RUNNING, None)``: going on)."""
        value = context.get_discrete_state(self._stops).get_value()
        return [(Stop(int(value[self.runs + r])),
                 None if value[self.runs + r] == 0 else float(value[r]))
                for r in range(self.runs)]

    def running(self, context) -> list[int]:
        """The runs still going in ``context`` (the block's own)."""
        return [r for r, (stop, _) in enumerate(self.stops(context)) if stop == Stop.RUNNING]

    def stop(self, context, run: int) -> None:
        """Stop run ``run`` now (``context``: the block's own): zero actuation, no updates."""
        stops = context.get_discrete_state(self._stops).get_value().copy()
        actuation = context.get_discrete_state(self._u).get_value().copy()
        _halt(actuation, self._actuation_index, stops, run, context.get_time(), Stop.CALLER)
        context.SetDiscreteState(self._stops, stops)
        context.SetDiscreteState(self._u, actuation)

    def _scratch_of(self, context, runs: "_Runs") -> list:
        """Every run's scratch contexts by element, in the block's ``context``."""
        return runs.no_scratch if self._scratch is None else self._scratch.Eval(context)

    def _views(self, context, discrete_state) -> tuple:
        """(X as (N, n), actuation, stops) of ``discrete_state``, to be written in place."""
        X = discrete_state.get_mutable_value(self._x).reshape(self.runs, self._size)
        return X, discrete_state.get_mutable_value(self._u), \
            discrete_state.get_mutable_value(self._stops)

    def _values(self, context):
        """``values(run)``: run ``run``'s robot ports (those its step reads) and inputs.

        As lists, from ``context``'s inputs, each port evaluated once.
        """
        plant = [(name, self._plant[name].Eval(context).tolist(), self._plant_lists[name])
                 for name in self._plant_read]
        inputs = [(name, port.Eval(context).tolist(), port.size() // self.runs)
                  for name, port in self._inputs.items()]

        def values(run: int) -> tuple[dict, dict]:
            return ({name: [whole[i] for i in index[run]] for name, whole, index in plant},
                    {name: whole[run * size:(run + 1) * size] for name, whole, size in inputs})

        return values

    def _run_python(self, context, discrete_state, first: bool) -> None:
        """Every run still going, stepped (or started) in Python, one after another."""
        X, A, stops = self._views(context, discrete_state)
        t = context.get_time()
        instant = Instant(t, 0 if first else control_step(t, self.T_c))
        runs = self.runs_of(context)
        scratch, values = self._scratch_of(context, runs), self._values(context)
        for r in np.flatnonzero(stops[self.runs:] == Stop.RUNNING).tolist():
            program = runs.programs[r]
            plant, inputs = values(r)
            try:
                if first:
                    x, actuation = program.start(instant, program.states(X[r].tolist()), plant,
                                                 inputs, scratch[r])
                else:
                    x, actuation = program.update(instant, X[r].tolist(), plant, inputs,
                                                  scratch[r])
            except Exception:  # the run stops; the others go on
                _halt(A, self._actuation_index, stops, r, t, Stop.START if first else Stop.STEP)
                continue
            if any(math.isnan(v) for v in actuation):
                _halt(A, self._actuation_index, stops, r, t, Stop.NAN)
                continue
            X[r] = x
            A[self._actuation_index[r]] = actuation

    def _update(self, context, discrete_state):
        if self._step is None:
            self._run_python(context, discrete_state, first=False)
        else:
            self._step(context, self.runs_of(context).groups, *self._views(context,
                                                                          discrete_state))

    def _start(self, context, discrete_state):
        self._run_python(context, discrete_state, first=True)


class _Runs:
    """The runs a context of an :class:`EnsembleLoop` runs (its parameter): read only.

    Their loops, programs (the kernels with their constants), and for a compiled step
    their constants grouped by type. A context's clone shares them.
    """

    def __init__(self, block: EnsembleLoop, loops: tuple):
        self.loops = loops
        """Place r's loop."""
        self.programs = [loop.program(float) for loop in loops]
        """Place r's program in float."""
        self.no_scratch = [p.scratch_by_element([]) for p in self.programs]
        """Scratch of programs without models."""
        self.groups = None if block._step is None else block._step.groups(self.programs)
        """The compiled step's (places, constants) by type of constants, or None."""

    def scratch(self) -> list:
        """New scratch contexts of every place's models, by element."""
        return [p.scratch_by_element([m.context.Clone() for m in p.models])
                for p in self.programs]

    def __deepcopy__(self, memo) -> "_Runs":
        return self   # read only: a cloned context runs the same runs


def _initial(loop, size: int) -> list[float]:
    """A loop's fused state at rest: its elements' default states, the kept signals zero."""
    initial = [v for e in loop.elements for v in e.default_state]
    return initial + [0.0] * (size - len(initial))


def _halt(A, index, stops, run: int, t: float, cause: int) -> None:
    """Stop ``run`` at ``t`` for ``cause``: its actuation zero, its stop recorded."""
    runs = len(stops) // 2
    for k in range(index.shape[1]):
        A[index[run, k]] = 0.0
    stops[run] = t
    stops[runs + run] = cause


def ensemble_source(schedule) -> str:
    """The source of the compiled ensemble step of a loop's ``schedule``.

    ``ensemble(t, T_c, X, A, U, R, runs, P, <p_NAME, S_NAME>..., <i_NAME>...)`` calls the
    fused step ``step`` (:class:`~vservo.systems.compiled_step.CompiledStep`) of every
    run of ``runs`` still going (``R``: the stops, :class:`Stop`), on its row of ``X``,
    its robot's values ``p_NAME[S_NAME[r]]``, its inputs ``i_NAME[r]`` and its constants
    ``P[j]``; its actuation goes to ``A[U[r]]``, or it stops (:func:`_halt`).
    """
    plant = [(f"p_{name}", f"S_{name}") for name in schedule.plant]
    inputs = [f"i_{name}" for name in schedule.inputs]
    arguments = ", ".join(["t", "T_c", "X", "A", "U", "R", "runs", "P",
                           *(a for pair in plant for a in pair), *inputs])
    reads = ", ".join(["t", "T_c", "X[r]", "a", *(f"{p}[{s}[r]]" for p, s in plant),
                       *(f"{i}[r]" for i in inputs), "P[j]"])
    return f"""def ensemble({arguments}):
    N = X.shape[0]
    a = np.zeros(U.shape[1])
    for j in range(runs.shape[0]):
        r = runs[j]
        if R[N + r] != {Stop.RUNNING.value}:
            continue
        cause = {Stop.RUNNING.value}
        try:
            step({reads})
        except Exception:
            cause = {Stop.STEP.value}
        if cause == {Stop.RUNNING.value}:
            for k in range(a.shape[0]):
                if math.isnan(a[k]):
                    cause = {Stop.NAN.value}
        if cause != {Stop.RUNNING.value}:
            halt(A, U, R, r, t, cause)
        else:
            for k in range(U.shape[1]):
                A[U[r, k]] = a[k]
"""


def _other_functions(programs, functions) -> str | None:
    """Which run's element has other functions than ``functions`` (by element), or None."""
    for r, program in enumerate(programs):
        for e, mine, own in zip(program.loop.elements, functions, program.kernels, strict=True):
            if mine != own.functions:
                return f"run {r}'s {e.name} has functions of its own"
    return None


_TYPES: dict = {}
"""numba's types of the constants met, by :func:`_type_key`."""


def _numba_type(value):
    """``numba.typeof(value)``, found once per :func:`_type_key` (a millisecond each)."""
    import numba

    key = _type_key(value)
    if key is None:
        return numba.typeof(value)
    if key not in _TYPES:
        _TYPES[key] = numba.typeof(value)
    return _TYPES[key]


def _type_key(value):
    """What numba's type of ``value`` depends on, as a key; None where not known here.

    A tuple (named or not) by its class and items' keys, an array by its dtype, number of
    dimensions, layout, whether it is writeable and aligned, a number or None by its type
    (an int within int64's range); anything else has no key (numba is asked each time).
    """
    if isinstance(value, tuple):
        keys = tuple(_type_key(item) for item in value)
        return None if None in keys else (type(value), keys)
    if isinstance(value, np.ndarray):
        flags = value.flags
        return (np.ndarray, value.dtype.str, value.ndim, flags.c_contiguous,
                flags.f_contiguous, flags.writeable, flags.aligned)
    if type(value) is int:
        return int if -2 ** 63 <= value < 2 ** 63 else None
    if value is None or type(value) in (float, bool, np.float64, np.int64, np.bool_):
        return type(value)
    return None


class _CompiledEnsemble:
    """An ensemble's control instant compiled: one call steps every run still going.

    The runs are called in groups of one type of constants (numba's): one group where
    every run's constants have the same types, as they have in an ensemble of one
    scenario's starts and gains.
    """

    @classmethod
    def make(cls, block: EnsembleLoop) -> tuple:
        """(the compiled step of ``block``'s runs, None), or (None, why it is not compiled)."""
        programs = [loop.program(float) for loop in block.loops]
        for r, program in enumerate(programs):
            why = compile_refusal(program)
            if why is not None:
                return None, why if r == 0 else f"run {r}: {why}"
        first = programs[0]
        why = _other_functions(programs, [k.functions for k in first.kernels])
        if why is not None:
            return None, why
        actuation = block._actuation_index.shape[1]
        step, why = compiled_step(first, _initial(first.loop, block._size), actuation)
        if why is not None:
            return None, why
        import numba

        try:
            return cls(block, step), None
        except numba.core.errors.NumbaError as error:
            return None, f"numba could not compile it ({str(error).strip().splitlines()[0]})"

    def __init__(self, block: EnsembleLoop, step):
        """Compile the ensemble step of ``block``'s runs around the fused ``step``."""
        import numba

        self.runs, self._T_c = block.runs, float(block.T_c)
        schedule = block.loops[0].schedule
        source = ensemble_source(schedule)
        digest = hashlib.sha256("\0".join([numba.__version__, source, step.kept_as,
                                           code_digest([_halt])]).encode())
        self._wrapper = kept_function(
            "ensemble", source, {"step": step.function, "np": np, "math": math,
                                 "halt": numba.njit(_halt)},
            digest.hexdigest()[:24], "An ensemble's step", f"calling {step.kept_as}")
        self._U = block._actuation_index
        self._plant = [(block._plant[name], block._plant_index[name])
                       for name in schedule.plant]
        self._inputs = [block._inputs[name] for name in schedule.inputs]
        first = block.loops[0]
        self._functions = [k.functions for k in first.program(float).kernels]
        sizes = dict(first.plant, **first.inputs)
        self._arrays = [a for name, (_, index) in zip(schedule.plant, self._plant, strict=True)
                        for a in (np.zeros(block._plant[name].size()), index)]
        self._arrays += [np.zeros((self.runs, sizes[name])) for name in schedule.inputs]
        self._X = np.zeros((self.runs, block._size))
        self._A = np.zeros(block.actuation_output.size())
        self.groups([loop.program(float) for loop in block.loops])

    def groups(self, programs) -> list:
        """The places of ``programs`` and their constants, grouped by the constants' types.

        Compiled for a type of constants not met before (numba raising TypingError for a
        constant of a type it has not); once per process for each.
        """
        import numba
        from numba.typed import List

        why = _other_functions(programs, self._functions)
        if why is not None:
            raise ValueError(f"EnsembleLoop: {why}: an ensemble runs one loop structure")
        groups = {}
        for r, program in enumerate(programs):
            params = tuple(k.params for k in program.kernels)
            try:
                kind = _numba_type(params)
            except ValueError as error:   # a constant of a type numba has not
                raise numba.core.errors.TypingError(f"run {r}'s constants: {error}") from None
            groups.setdefault(kind, []).append((r, params))
        out = []
        for members in groups.values():
            params = List()
            for _, p in members:
                params.append(p)
            out.append((np.array([r for r, _ in members], dtype=np.int64), params))
        for runs, params in out:
            args = (0.0, self._T_c, self._X, self._A, self._U, np.zeros(2 * self.runs), runs,
                    params, *self._arrays)
            self._wrapper = compile_kept(self._wrapper, tuple(numba.typeof(a) for a in args))
        return out

    def __call__(self, context, groups: list, X, A, R) -> None:
        """Step every run still going at the control instant of ``context``, in place.

        ``groups``: the places and their constants (:meth:`groups`).
        """
        arrays = [a for port, index in self._plant for a in (port.Eval(context), index)]
        arrays += [port.Eval(context).reshape(self.runs, -1) for port in self._inputs]
        t = context.get_time()
        for runs, params in groups:
            self._wrapper(t, self._T_c, X, A, self._U, R, runs, params, *arrays)
