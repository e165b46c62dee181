"""The fused form's control instant compiled: every element's functions in one call.

A loop whose kernels are all :class:`~vservo.systems.element.FunctionKernel` s can have
its update at a control instant -- what :meth:`LoopProgram.update
<vservo.systems.loop.LoopProgram>` does in Python -- written out once as a function of
arrays and compiled by numba (an optional dependency: ``pip install vservo[compiled]``).
The elements' functions, and the papers' equations they call, are compiled as they are
written; the constants of each element are given at run time, so that one compilation
serves every scenario of the same loop structure in a process. The fused block
(:class:`~vservo.systems.fused_loop.FusedLoop`) calls it on its state's memory in place.

It prints the loop's schedule (:attr:`Loop.schedule <vservo.systems.loop.Loop.schedule>`),
as the Python step does: the same calls, in the same order, under the same conditions,
the same kept signals reused. Only float runs compiled, and results agree with the
Python form to rounding (the same operations: bit for bit where numba keeps them).
"""

import hashlib
import importlib.util
import math
import os
import stat
import sys
import traceback
import types
import warnings
from pathlib import Path

import numpy as np

from vservo.support.files import atomic_output
from vservo.systems.loop import guarded

__all__ = ["compile_refusal", "CompileRefusedError", "CompiledStep", "compiled_step",
           "kept_function", "compile_kept", "code_digest"]

_NUMBA = "numba is not installed (pip install 'vservo[compiled]')"


def compile_refusal(program) -> str | None:
    """Why ``program``'s update cannot be compiled (None: it can).

    Every element that keeps it in Python, and why.
    """
    if importlib.util.find_spec("numba") is None:
        return _NUMBA
    if program.T is not float:
        return "only float is compiled"
    refusals = [f"{e.name}: {kernel.compile_refusal}" for e, kernel
                in zip(program.loop.elements, program.kernels, strict=True)
                if kernel.compile_refusal is not None]
    if refusals:
        return "; ".join(refusals)
    abstract = [name for name, size in program.loop.inputs.items() if not size]
    if abstract:
        return f"the loop reads the image {', '.join(abstract)}"
    return None


class CompileRefusedError(ValueError):
    """A program whose step cannot be compiled (:func:`compile_refusal` says why)."""

    def __init__(self, why: str):
        super().__init__(f"the fused step cannot be compiled: {why}")
        self.why = why


_JITTED: dict = {}


def _jit(function):
    """``function`` compiled by numba, and the plain Python functions it calls.

    Its globals are rebound to their compiled forms; each is compiled once per process.
    """
    reached = _reached([function])
    key = (function, code_digest(reached))   # its code and its callees' as they are now
    if key in _JITTED:
        return _JITTED[key]
    import numba

    namespace = dict(function.__globals__)
    for callee in reached[1:]:
        if callee.__name__ in _names(function.__code__) and \
                namespace.get(callee.__name__) is callee:
            namespace[callee.__name__] = _jit(callee)
    copy = types.FunctionType(function.__code__, namespace, function.__name__,
                              function.__defaults__, function.__closure__)
    _JITTED[key] = compiled = numba.njit(copy)
    return compiled


def _store(X, start, values):
    """X[start:start + len(values)] = values (any sequence)."""
    for j in range(len(values)):
        X[start + j] = values[j]


class CompiledStep:
    """A loop program's update at a control instant, compiled (see the module docstring).

    ``step(t, X, A, arrays)``: at the control instant t (k = round(t / T_c)), ``X`` is
    the fused state (the elements', then the kept signals) before the instant,
    overwritten with the state after it; ``A`` the actuation, overwritten; ``arrays``
    the robot's ports and then the loop's inputs the elements read, in the order of
    :attr:`plant` and :attr:`inputs`.
    """

    def __init__(self, program, state, actuation: int):
        """Write out ``program``'s update and compile it.

        For the fused state ``state``'s size and ``actuation`` torques
        (:func:`compile_refusal` must be None).
        """
        import numba

        why = compile_refusal(program)
        if why is not None:
            raise CompileRefusedError(why)
        self.program = program
        self.plant = list(program.schedule.plant)
        self.inputs = list(program.schedule.inputs)
        self.source, names = _write(program)
        self.function = function = _compiled(self.source, names)
        """The compiled step (numba's dispatcher), for compiled code that calls it (the
        ensemble's step, :mod:`~vservo.systems.ensemble_loop`)."""
        self._params = tuple(k.params for k in program.kernels)
        sizes = dict(program.loop.plant, **program.loop.inputs)
        self._T_c = float(program.loop.T_c)
        args = (0.0, self._T_c, np.array(state, dtype=float), np.zeros(actuation),
                *(np.zeros(sizes[name]) for name in (*self.plant, *self.inputs)),
                self._params)
        try:
            signature = tuple(numba.typeof(a) for a in args)
        except ValueError as error:   # a constant of a type numba has not (an object)
            raise numba.core.errors.TypingError(f"its constants: {error}") from None
        self.function = function = compile_kept(function, signature)
        self._entry = function.overloads[signature].entry_point   # called without dispatch

    @property
    def kept_as(self) -> str:
        """The name of the file it is compiled from (:func:`kept_function`): its identity."""
        return Path(self.function.py_func.__code__.co_filename).stem

    def __call__(self, t: float, X: np.ndarray, A: np.ndarray, arrays: list) -> None:
        """Run the control instant at time ``t`` (see the class docstring)."""
        self._entry(t, self._T_c, X, A, *arrays, self._params)


def compiled_step(program, state, actuation: int) -> tuple:
    """(the compiled step of ``program``, None), or (None, why it is not compiled).

    It is compiled here, for the fused state ``state``'s size and ``actuation`` torques;
    a function numba cannot compile, or a cache folder that cannot be written, is
    reported (the fused form then runs in Python).
    """
    try:
        import numba
    except ImportError:
        return None, _NUMBA
    try:
        step = CompiledStep(program, state, actuation)
    except CompileRefusedError as refused:
        return None, refused.why
    except numba.core.errors.NumbaError as error:
        first = str(error).strip().splitlines()[0]
        return None, f"numba could not compile it ({first})"
    except OSError as error:   # the cache folder: not a folder, not writable
        return None, (f"its cache folder {cache_folder()} cannot be written "
                      f"({error.strerror or error}; set VSERVO_CACHE)")
    return step, None


_STEPS: dict = {}
"""The compiled functions this process has made, by the name and key of their file."""


def _compiled(source: str, names: dict):
    """The step written in ``source`` over the functions ``names``, compiled once.

    Compiled once per process and kept on disk (:func:`kept_function`) under a digest
    of the source, numba's version, which function each name is, and the code of every
    function it compiles (as it is in memory): an edited or another function is never
    served from an old compilation.
    """
    import numba

    reached = _reached([*names.values(), _store])
    digest = hashlib.sha256("\0".join([numba.__version__, source]).encode())
    for name in sorted(names):
        digest.update(f"{name}={_qualified(names[name])}\0".encode())
    digest.update(code_digest(reached).encode())
    files = sorted({Path(f.__code__.co_filename).name for f in reached})
    return kept_function("step", source, {**{n: _jit(f) for n, f in names.items()},
                                          "math": math, "_store": _jit(_store)},
                         digest.hexdigest()[:24], "A fused loop's step",
                         f"over functions of {', '.join(files)}")


def kept_function(name: str, source: str, namespace: dict, key: str, title: str, about: str):
    """The function ``name`` that ``source`` defines, compiled by numba and kept on disk.

    ``source`` runs in a module of its own whose globals are ``namespace`` (compiled
    functions, modules); numba keeps its compilation beside the module's file,
    ``<name>_<key>.py`` in :func:`cache_folder`, so a later process loads it instead of
    compiling. ``key`` must change whenever what the function compiles to may (its
    source, numba's version, the code of every function it calls): numba serves a
    compilation by the file's content alone. What runs is always ``source`` as given,
    never the file as it is: the file is rewritten when it is not that text
    (:func:`_kept_entry`). ``title`` and ``about`` head the file (what it is, what it
    calls). Compiled once per process (the same dispatcher for the same name and key).
    """
    import numba

    if (name, key) in _STEPS:
        return _STEPS[name, key]
    path = cache_folder() / f"{name}_{key}.py"
    text = (f"# {title}, written by vservo.systems.compiled_step under the key {key},\n"
            f"# {about}.\n{source}")
    kept = _kept_entry(path, text)
    module = sys.modules[f"vservo_step_{path.stem}"] = types.ModuleType(  # numba finds it
        f"vservo_step_{path.stem}")
    module.__file__ = str(path)
    module.__dict__.update(namespace)
    exec(compile(text, str(path), "exec"), module.__dict__)   # this text, not the file
    _STEPS[name, key] = numba.njit(cache=kept)(getattr(module, name))
    return _STEPS[name, key]


def compile_kept(function, signature):
    """``function`` (a :func:`kept_function`) compiled for ``signature``; the dispatcher.

    Where numba's cache of it cannot be read, it is compiled anew for this process only
    (:func:`_uncached`), and that dispatcher is returned.
    """
    try:
        function.compile(signature)
    except Exception as error:
        if not _from_numba_cache(error):
            raise
        function = _uncached(function, error)
        function.compile(signature)
    return function


def _from_numba_cache(error: Exception) -> bool:
    """Whether ``error`` was raised loading numba's cache files (not compiling)."""
    where = os.path.join("numba", "core", "caching.py")
    return any(frame.filename.endswith(where)
               for frame in traceback.extract_tb(error.__traceback__))


def _uncached(function, error: Exception):
    """``function`` (a step's dispatcher) compiled anew, not from numba's cache, and said.

    numba's index of a step's compilations is a pickle, loaded by reference to the
    modules of what it holds: one written where a law's module could be imported by its
    name cannot be read where it cannot (or one damaged), and numba then raises instead
    of compiling. The step is compiled for this process only; the files are left as
    they are (the folder may be the user's).
    """
    import numba

    path = Path(function.py_func.__code__.co_filename)
    warnings.warn(f"numba's cache of the compiled step {path} cannot be read "
                  f"({type(error).__name__}: {error}); compiled again for this process "
                  f"only (remove {path.parent / '__pycache__'} to keep it again)",
                  stacklevel=3)
    fresh = numba.njit(cache=False)(function.py_func)
    _STEPS.update({key: fresh for key, kept in _STEPS.items() if kept is function})
    return fresh


def _kept_entry(path: Path, text: str) -> bool:
    """Whether the step ``text`` is kept on disk at ``path`` (numba's cache beside it).

    An entry that is not ``text`` (edited, cut short, empty, another key's) is a miss:
    written again, with a warning naming it. numba loads its cache files (pickles) by
    the step file's content alone, so they are only as trustworthy as their folder:
    the cache folder and its ``__pycache__`` (where numba writes) are made, when
    missing, the user's alone before numba runs (:func:`_users_alone`), and nothing is
    kept in one that others can write (a warning says so; the step is then compiled for
    this process only). A folder that exists is never changed: it may be the user's.
    """
    folder = path.parent
    shared = next((p for p in (folder, folder / "__pycache__") if not _users_alone(p)), None)
    if shared is not None:
        warnings.warn(f"the compiled steps' cache folder {shared} can be written by others "
                      "than you: nothing of it is used, the step is compiled for this "
                      "process only (chmod go-w it, or set VSERVO_CACHE)", stacklevel=2)
        return False
    try:
        found = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        found = None
    except ValueError:   # not UTF-8
        found = ""
    if found != text:
        if found is not None:
            warnings.warn(f"{path}: not the step vservo writes for its key (edited, cut "
                          "short or empty); written and compiled again", stacklevel=2)
        with atomic_output(path, "w") as handle:
            handle.write(text)
    return True


def _users_alone(folder: Path) -> bool:
    """Whether no one but the user can write ``folder``; a missing one is made so.

    A missing folder is made with mode 0o700, whatever the umask (under 002 numba would
    make its ``__pycache__`` writable by the group). One that exists is left as it is,
    its files too: the user may have named it (``VSERVO_CACHE``).
    """
    os.makedirs(folder, mode=0o700, exist_ok=True)
    status = folder.stat()
    return status.st_uid == os.geteuid() and not status.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def _qualified(function) -> str:
    """``module.qualname`` of a function."""
    return f"{function.__module__}.{function.__qualname__}"


def code_digest(functions: list) -> str:
    """A digest of what these functions compile to: their names, code and defaults."""
    digest = hashlib.sha256()
    for function in sorted(functions, key=_qualified):
        digest.update(f"{_qualified(function)}\0{function.__defaults__!r}\0".encode())
        digest.update(_code_bytes(function.__code__))
    return digest.hexdigest()


def _code_bytes(code) -> bytes:
    """A code object's bytecode, names and constants, with the code inside it."""
    parts = [code.co_code, repr((code.co_names, code.co_varnames)).encode()]
    parts += [_code_bytes(c) if isinstance(c, types.CodeType) else repr(c).encode()
              for c in code.co_consts]
    return b"\1".join(parts)


def _reached(functions: list) -> list:
    """The plain functions ``functions`` call, through their globals, and themselves."""
    out, todo = [], list(functions)
    while todo:
        function = todo.pop()
        if function in out:
            continue
        out.append(function)
        todo += [value for name in _names(function.__code__)
                 if isinstance(value := function.__globals__.get(name), types.FunctionType)
                 and not value.__module__.startswith(("numpy", "numba"))]
    return out


def _names(code) -> set:
    """The global names a code object reads, and those of the code inside it.

    A list comprehension is a code object of its own.
    """
    out = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            out |= _names(const)
    return out


def cache_folder() -> Path:
    """Where compiled steps are kept.

    ``$VSERVO_CACHE``, else vservo's folder in the user's cache (``$XDG_CACHE_HOME`` or
    ``~/.cache``).
    """
    if os.environ.get("VSERVO_CACHE"):
        return Path(os.environ["VSERVO_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "vservo" / \
        "compiled"


def _write(program) -> tuple[str, dict]:
    """The source of the compiled step, and the functions it calls by name.

    The loop's :attr:`~vservo.systems.loop.Loop.schedule` printed for numba: element
    i's functions are ``O{i}``, ``U{i}`` and ``S{i}``; each update is stored in ``X``
    as soon as it is made (the steps before the instant read copies of the states);
    an output made only when an element sampled stores its outputs in their kept
    place, from where the steps after it read them.
    """
    schedule = program.schedule
    names = {f"{letter}{i}": kernel.functions[kind]
             for i, kernel in enumerate(program.kernels)
             for kind, letter in (("output", "O"), ("update", "U"), ("samples", "S"))
             if kernel.functions[kind] is not None}
    lines = ["k = round(t / T_c)   # the control instant's index (control_step)"]
    lines += [f"s{i} = X[{start}:{stop}].copy()" for i, start, stop in schedule.states]
    lines += [f"k{j} = X[{start}:{stop}].copy()" for j, (start, stop) in enumerate(schedule.kept)]
    writer = _Writer(schedule)
    for when, steps in guarded(schedule.instant):
        body = [line for step in steps for line in writer.lines(step)]
        lines += body if when is None else [f"if c{when}:", *(f"    {line}" for line in body)]
    lines += [f"v{i} = X[{start}:{stop}]" for i, start, stop in schedule.states]
    for step in schedule.after:
        lines += writer.lines(step)
    for j, read in enumerate(schedule.kept_after):
        if read.name not in writer.stored:
            lines.append(f"_store(X, {schedule.kept[j][0]}, {writer.read(read)})")
    lines.append(f"_store(A, 0, {writer.read(schedule.actuation)})")
    arguments = ", ".join(["t", "T_c", "X", "A", *(f"p_{n}" for n in schedule.plant),
                           *(f"i_{n}" for n in schedule.inputs), "P"])
    source = f"def step({arguments}):\n" + "".join(f"    {line}\n" for line in lines)
    return source, names


class _Writer:
    """A schedule's steps as lines of the compiled step (see :func:`_write`)."""

    def __init__(self, schedule):
        self.schedule = schedule
        self.stateful = {i: start for i, start, _ in schedule.states}
        self.stored = set()
        """The outputs made only when an element sampled: read from their kept place."""

    def lines(self, step) -> list[str]:
        """The lines of one step."""
        i, P = step.element, f"P[{step.element}]"
        if step.call == "samples":
            return [f"{step.binds} = S{i}(k, {P})"]
        args = "".join(f"{self.read(a)}, " for a in step.args)
        if step.call == "update":
            return [f"{step.binds} = U{i}(t, k, s{i}, {args}{P}, math)",
                    f"_store(X, {self.stateful[i]}, {step.binds})"]
        state = f"{'v' if step.after else 's'}{i}" if i in self.stateful else "None"
        call = f"{step.binds} = O{i}(t, k, {state}, {args}{P}, math)"
        if not step.recompute_if:
            return [call]
        self.stored.add(step.binds)
        stores = [f"    _store(X, {self.schedule.kept[j][0]}, {step.binds}[{k}])"
                  for k, j in enumerate(step.reuse)]
        return [f"if {' or '.join(f'c{j}' for j in step.recompute_if)}:", f"    {call}",
                *stores]

    def read(self, read) -> str:
        """A step's argument (None: an input not given)."""
        if read is None:
            return "None"
        if read.kind == "output" and read.name in self.stored:
            step = next(s for s in self.schedule.after if s.binds == read.name)
            start, stop = self.schedule.kept[step.reuse[read.index]]
            return f"X[{start}:{stop}]"
        return read.variable
