"""A servo loop as an ordered list of elements and their wiring, and how it is evaluated.

A :class:`Loop` names its elements (:mod:`vservo.systems.element`), where each element
input comes from -- another element's output (``"camera.feature"``), the robot
(``"plant.state"``) or an input of the loop (``"input.target"``, given by whoever builds
the diagram) -- which output drives the robot's actuators, and which signals it
exports (the columns of a run's log). From that list alone follow

* the order in which the elements are primed and their outputs evaluated (each after
  the elements it reads from);
* the state layout of the fused form (every element's labelled state, then the signals
  it keeps after each instant), and the map from it to the reference diagram's state;
* which exported signals the fused form keeps and which it computes from the log
  (those that read the robot, the time or a loop input directly).

:class:`LoopProgram` evaluates a loop in one scalar type as Drake's events would: at a
control instant every discrete element is updated from the values before the instant,
then the kept signals are computed from the fresh state.
"""

import dataclasses as dc
import functools

from vservo.systems.drake_element import has_state
from vservo.systems.element import Element, Instant, Port

__all__ = ["Source", "Loop", "LoopProgram", "FUSED_REFUSAL"]

FUSED_REFUSAL = ("the fused form runs a multirate loop whose actuation is held between "
                 "control instants: {why}")
"""The one rule of what the fused form cannot run (:meth:`Loop.fused_refusal`)."""


@dc.dataclass(frozen=True)
class Source:
    """Where a signal comes from: an element's output, the robot, or a loop input."""

    kind: str
    """``element``, ``plant`` or ``input``."""
    name: str
    """The element's name, the plant port (``state``) or the loop input's name."""
    port: str = ""
    """The element's output port (for ``element``)."""

    @staticmethod
    def parse(text: str) -> "Source":
        """``"camera.feature"``, ``"plant.state"`` or ``"input.target"``."""
        head, _, tail = text.partition(".")
        if not tail:
            raise ValueError(f"a loop source is 'element.output', 'plant.PORT' or "
                             f"'input.NAME', got '{text}'")
        if head == "plant":
            return Source("plant", tail)
        if head == "input":
            return Source("input", tail)
        return Source("element", head, tail)

    def __str__(self) -> str:
        return f"{self.name}.{self.port}" if self.kind == "element" else \
            f"{self.kind}.{self.name}"


class Loop:
    """The elements of a servo loop, their wiring, its actuation and its exported signals."""

    def __init__(self, elements, wires: dict, *, actuation: str, exports: dict,
                 plant: dict, inputs: dict | None = None, T_c: float):
        """Check and keep a loop.

        Parameters
        ----------
        elements : sequence of Element
            The elements, unique names.
        wires : dict
            ``"element.input": "source"`` for every element input (see :class:`Source`).
        actuation : str
            The source of the robot's actuation (``"inner_loop.torque"``).
        exports : dict
            Log column -> source (``"feature": "vision.feature"``).
        plant : dict
            The robot's ports the loop reads: name -> size (``{"state": 4}``).
        inputs : dict, optional
            The loop's own inputs: name -> size, or a :class:`Port` (size 0: an abstract
            value, such as an image).
        T_c : float
            The control period (s).

        """
        self.elements = tuple(elements)
        self.T_c = float(T_c)
        self.plant = dict(plant)
        self.input_ports = {name: p if isinstance(p, Port) else Port(name, int(p))
                            for name, p in (inputs or {}).items()}
        self.inputs = {name: p.size for name, p in self.input_ports.items()}
        self.index = {}
        for i, e in enumerate(self.elements):
            if e.name in self.index or e.name in ("plant", "input"):
                raise ValueError(f"loop: the element name '{e.name}' is used twice or "
                                 "reserved")
            self.index[e.name] = i
        self.sources = []
        for e in self.elements:
            row = []
            for port in e.inputs:
                key = f"{e.name}.{port.name}"
                if key not in wires:
                    raise ValueError(f"loop: the input {key} is not wired")
                row.append(self._check(Source.parse(wires[key]), port.size, key))
            self.sources.append(tuple(row))
        extra = set(wires) - {f"{e.name}.{p.name}" for e in self.elements for p in e.inputs}
        if extra:
            raise ValueError(f"loop: wires to unknown inputs {sorted(extra)}")
        self.actuation = Source.parse(actuation)
        self._check(self.actuation, None, "the actuation")
        self.exports = {name: self._check(Source.parse(text), None, f"export '{name}'")
                        for name, text in exports.items()}
        self.order = self._order()
        self._kept = self._find_kept()
        self._layout = self._find_layout()
        self._evaluated = [(name, s) for name, s in self.exports.items() if s not in self._kept]
        self._programs = {}

    def program(self, T: type) -> "LoopProgram":
        """The loop's :class:`LoopProgram` in scalar type ``T`` (made once)."""
        if T not in self._programs:
            self._programs[T] = LoopProgram(self, T)
        return self._programs[T]

    def _check(self, source: Source, size, key: str) -> Source:
        if source.kind == "plant":
            have = self.plant.get(source.name)
        elif source.kind == "input":
            have = self.inputs.get(source.name)
        else:
            if source.name not in self.index:
                raise ValueError(f"loop: {key} reads '{source}': no element '{source.name}'")
            have = self.element(source.name).output(source.port).size
        if have is None:
            raise ValueError(f"loop: {key} reads '{source}', which the loop does not have")
        if size is not None and have != size:
            raise ValueError(f"loop: {key} has size {size}, its source '{source}' {have}")
        return source

    def element(self, name: str) -> Element:
        """The element called ``name``."""
        if name not in self.index:
            raise ValueError(f"loop: no element '{name}' (elements: "
                             f"{', '.join(self.index)})")
        return self.elements[self.index[name]]

    def _order(self) -> tuple[int, ...]:
        """Element indices, each after every element it reads from (list order on ties)."""
        reads = [{self.index[s.name] for s in row if s.kind == "element"}
                 for row in self.sources]
        done, order = set(), []
        while len(order) < len(self.elements):
            ready = [i for i in range(len(self.elements))
                     if i not in done and reads[i] <= done | {i}]
            if not ready:
                left = [self.elements[i].name for i in range(len(self.elements))
                        if i not in done]
                raise ValueError(f"loop: the elements {left} read from each other in a "
                                 "cycle; one of them must hold its output in its state")
            order.append(ready[0])
            done.add(ready[0])
        return tuple(order)

    # -- what the fused form stores and derives ----------------------------------------
    def reads(self, source: Source) -> set[str]:
        """What a signal depends on at an instant: ``state``, ``plant``, ``time``, ``input``."""
        if source.kind != "element":
            return {source.kind}
        e = self.element(source.name)
        out = {"state"} if e.state else set()
        if e.timed:
            out.add("time")
        for port, upstream in zip(e.inputs, self.sources[self.index[e.name]], strict=True):
            if port.name in e.direct:
                out |= self.reads(upstream)
        return out

    def kept(self) -> list[Source]:
        """The signals the fused form computes after each instant and keeps in its state.

        Those that read only the elements' state (held values) and are exported or read
        by an element's update: the log shows them as the reference diagram's ports give
        them between two instants, and the next instant's updates read them from there
        instead of computing them again (they cannot have changed in between). An
        element one of whose outputs is kept has all of them kept when they read only
        the state, so that it is not computed again while that state is unchanged (CH's
        law, whose measured task is logged, between two images).
        """
        return list(self._kept)

    def _find_kept(self) -> list[Source]:
        """The kept signals (:meth:`kept`), found once."""
        wanted = list(self.exports.values())
        for e, row in zip(self.elements, self.sources, strict=True):
            if e.state and e.rate == "discrete":
                wanted += row
        out = []
        for source in wanted:
            if source.kind == "element" and source not in out and \
                    self.reads(source) <= {"state"}:
                out.append(source)
        for e in self.elements:   # all of an element's outputs, so that it is not computed
            outputs = [Source("element", e.name, p.name) for p in e.outputs]  # again
            if any(o in out for o in outputs) and \
                    all(self.reads(o) <= {"state"} for o in outputs):
                out += [o for o in outputs if o not in out]
        return out

    def evaluated(self) -> list[tuple[str, Source]]:
        """The exported signals computed from a log row (they read the robot or the time)."""
        return list(self._evaluated)

    def fused_refusal(self) -> str | None:
        """Why this loop cannot run fused (None when it can): the one rule, in one place."""
        stateful = [e.name for e in self.elements if e.system is not None and has_state(e.system)]
        if stateful:
            return FUSED_REFUSAL.format(why=f"the user's block {', '.join(stateful)} has a "
                                        "state of its own")
        continuous = [e.name for e in self.elements if e.rate == "continuous" and e.state]
        if continuous:
            return FUSED_REFUSAL.format(why=f"{', '.join(continuous)} has a continuous state "
                                        "(the continuous loop)")
        if self.actuation.kind != "element" or \
                self.reads(self.actuation) - {"state"}:
            return FUSED_REFUSAL.format(why=f"the actuation {self.actuation} reads "
                                        f"{', '.join(sorted(self.reads(self.actuation)))}")
        return None

    def layout(self) -> dict[str, slice]:
        """Where each element's state, and each kept signal, sits in the fused state."""
        return dict(self._layout)

    def _find_layout(self) -> dict[str, slice]:
        """The fused state's layout (:meth:`layout`), found once."""
        out, start = {}, 0
        for e in self.elements:
            out[e.name] = slice(start, start + len(e.state))
            start += len(e.state)
        for source in self.kept():
            size = self.element(source.name).output(source.port).size
            out[f"kept.{source}"] = slice(start, start + size)
            start += size
        return out

    def labels(self) -> list[str]:
        """The fused state's labels: ``element.label``, then ``kept.element.port[k]``."""
        out = [label for e in self.elements for label in e.labels]
        for source in self.kept():
            size = self.element(source.name).output(source.port).size
            out += [f"kept.{source}[{k}]" for k in range(size)]
        return out


class LoopProgram:
    """A loop's kernels in one scalar type, evaluated as Drake's events would be."""

    def __init__(self, loop: Loop, T: type):
        """Make every element's kernel for scalar type ``T``."""
        self.loop, self.T = loop, T
        self.kernels = [e.kernel(T) for e in loop.elements]
        layout = loop.layout()
        self.slices = [layout[e.name] for e in loop.elements]
        self.size = sum(len(e.state) for e in loop.elements)
        self.kept = loop.kept()
        self.direct = [tuple(p.name in e.direct for p in e.inputs) for e in loop.elements]
        self.discrete = [i for i in loop.order if loop.elements[i].state
                          and loop.elements[i].rate == "discrete"]
        self.plant_read = [name for name in loop.plant
                           if any(s.kind == "plant" and s.name == name
                                  for row in loop.sources for s in row)]
        """The robot's ports the elements read (an exported one is logged, not read)."""
        self.update = self._written_step()

    @property
    def models(self) -> list:
        """Every kernel's RobotModels, in order (one scratch context each)."""
        return [m for k in self.kernels for m in k.models]

    @functools.cached_property
    def offline_scratch(self) -> list[list]:
        """Scratch contexts by element, for evaluating outside a block (a log's rows)."""
        return self.scratch_by_element([m.context.Clone() for m in self.models])

    def scratch_by_element(self, scratch: list) -> list[list]:
        """Split the scratch contexts of :attr:`models` by element."""
        out, start = [], 0
        for k in self.kernels:
            out.append(scratch[start:start + len(k.models)])
            start += len(k.models)
        return out

    def states(self, x: list) -> list[list]:
        """Each element's state, from the fused state ``x``."""
        return [x[s] for s in self.slices]

    def evaluator(self, instant: Instant, states: list, plant: dict, inputs: dict,
                  scratch: list):
        """``value(source)`` at an instant, each element's outputs computed once."""
        cache = {}

        def value(source: Source):
            if source.kind == "plant":
                return plant[source.name]
            if source.kind == "input":
                return inputs[source.name]
            i = self.loop.index[source.name]
            if i not in cache:
                u = [value(s) if direct else None
                     for s, direct in zip(self.loop.sources[i], self.direct[i], strict=True)]
                cache[i] = self.kernels[i].output(instant, states[i], u, scratch[i])
            e = self.loop.elements[i]
            return cache[i][[p.name for p in e.outputs].index(source.port)]

        return value

    def start(self, instant: Instant, states: list, plant: dict, inputs: dict,
              scratch: list) -> tuple[list, list]:
        """(fused state, actuation) at the start: the elements primed one after another.

        Each element is primed from the values its sources have once primed (as if at
        rest before t = 0); then the kept signals and the actuation are computed.
        """
        new = list(states)
        for i in self.loop.order:
            if self.loop.elements[i].state and self.kernels[i].primes:
                value = self.evaluator(instant, new, plant, inputs, scratch)
                u = [value(s) for s in self.loop.sources[i]]
                new[i] = self.kernels[i].start(instant, new[i], u, scratch[i])
        after = self.evaluator(instant, new, plant, inputs, scratch)
        x = [v for state in new for v in state] + [v for s in self.kept for v in after(s)]
        return x, after(self.loop.actuation)

    def kept_from(self, x: list, scratch: list) -> tuple[list, list]:
        """(kept signals, actuation) of the elements' states ``x`` (the fused layout).

        They read the elements' state only, at any instant.
        """
        value = self.evaluator(Instant(t=0.0, step=0), self.states(x), {}, {}, scratch)
        return [v for s in self.kept for v in value(s)], value(self.loop.actuation)

    # -- the update at a control instant, written out as one Python function ----------
    def _written_step(self):
        """``update(instant, x, plant, inputs, scratch) -> (x_next, actuation)``.

        What Drake's events do at a control instant (every discrete element updated from
        the values before it, the kept signals from before read again rather than
        computed, an element that samples at some instants only left as it is, its
        inputs not computed, at the others; then the kept signals and the actuation from
        the fresh state), written
        out as one Python function: each element's outputs computed once, in the loop's
        order, from local variables (no look-ups at run time). ``x`` is the fused state
        (the elements', then the kept signals), ``scratch`` the contexts by element.
        """
        loop, lines = self.loop, []
        names = {"K": [k.output for k in self.kernels], "U": [k.update for k in self.kernels]}
        for i, s in enumerate(self.slices):
            if loop.elements[i].state:
                lines.append(f"s{i} = x[{s.start}:{s.stop}]")
        known, start = {}, self.size
        for j, source in enumerate(self.kept):
            size = loop.element(source.name).output(source.port).size
            lines.append(f"k{j} = x[{start}:{start + size}]")
            known[source] = f"k{j}"
            start += size
        for name in self.plant_read:
            lines.append(f"p_{name} = plant[{name!r}]")
        for name in loop.inputs:
            lines.append(f"i_{name} = inputs[{name!r}]")
        sparse = {i for i in self.discrete if self.kernels[i].sparse}
        names["S"] = [k.samples for k in self.kernels]
        pre = self._emit(lines, known, "s", "o",
                         [s for i in self.discrete if i not in sparse for s in loop.sources[i]])
        for i in self.discrete:
            if i not in sparse:
                args = ", ".join(pre[s] for s in loop.sources[i])
                lines.append(f"n{i} = U[{i}](instant, s{i}, [{args}], scratch[{i}])")
                continue
            block = []    # its inputs computed only at the instants it samples
            own = self._emit(block, {**known, **pre}, "s", f"c{i}_", loop.sources[i])
            args = ", ".join(own[s] for s in loop.sources[i])
            lines += [f"if S[{i}](instant.step):", *(f"    {line}" for line in block),
                      f"    n{i} = U[{i}](instant, s{i}, [{args}], scratch[{i}])", "else:",
                      f"    n{i} = s{i}"]
        for i, e in enumerate(loop.elements):
            if e.state and i not in self.discrete:
                lines.append(f"n{i} = s{i}")
        post = self._emit(lines, {}, "n", "q", [*self.kept, loop.actuation], before=known)
        parts = [f"n{i}" for i, e in enumerate(loop.elements) if e.state]
        parts += [post[s] for s in self.kept]
        lines.append(f"return [{', '.join(f'*{p}' for p in parts)}], {post[loop.actuation]}")
        source = "def update(instant, x, plant, inputs, scratch):\n" + "".join(
            f"    {line}\n" for line in lines)
        exec(compile(source, f"<fused loop of {len(loop.elements)} elements>", "exec"), names)
        return names["update"]

    def _emit(self, lines: list, known: dict, state: str, prefix: str, wanted,
              before: dict | None = None) -> dict:
        """Lines computing the outputs that ``wanted`` signals need; source -> expression.

        Elements are evaluated in the loop's order, each once, from the states
        ``{state}i``; ``known`` signals are not computed again. After the instant
        (``before``: the kept signals from before it), an element every output of which
        was kept, and whose outputs read only states the instant left as they were
        (a hold between two samples returns its state itself), is not computed again:
        its outputs are the kept ones (CH's law runs once per image this way).
        """
        loop, expression = self.loop, dict(known)
        needed = self.needed(wanted, expression)
        for i in (i for i in loop.order if i in needed):
            args = ", ".join(self.arguments(i, expression, prefix))
            x = f"{state}{i}" if loop.elements[i].state else "[]"
            call = f"{prefix}{i} = K[{i}](instant, {x}, [{args}], scratch[{i}])"
            reads = self.states_read(i)
            outputs = [Source("element", loop.elements[i].name, p.name)
                       for p in loop.elements[i].outputs]
            if before and reads and all(o in before for o in outputs):
                unchanged = " and ".join(f"n{j} is s{j}" for j in sorted(reads))
                kept = ", ".join(before[o] for o in outputs)
                lines += [f"if {unchanged}:", f"    {prefix}{i} = [{kept}]", "else:",
                          f"    {call}"]
            else:
                lines.append(call)
        return {source: self.named(source, expression, prefix) for source in wanted}

    def arguments(self, i: int, known: dict, prefix: str) -> list[str]:
        """The names of element i's inputs in a written-out output call (None: not direct)."""
        return [self.named(s, known, prefix) if direct else "None"
                for s, direct in zip(self.loop.sources[i], self.direct[i], strict=True)]

    def needed(self, wanted, known: dict) -> set:
        """The elements (indices) whose outputs the ``wanted`` signals need.

        Directly or through direct inputs; the ``known`` signals are not computed.
        """
        loop, needed = self.loop, set()

        def need(source):
            if source in known or source.kind != "element":
                return
            i = loop.index[source.name]
            if i in needed:
                return
            needed.add(i)
            for s, direct in zip(loop.sources[i], self.direct[i], strict=True):
                if direct:
                    need(s)

        for source in wanted:
            need(source)
        return needed

    def named(self, source, known: dict, prefix: str) -> str:
        """The name of ``source`` in a written-out step.

        A ``known`` expression, the robot's port ``p_NAME``, the loop input ``i_NAME``, or
        output k of element i, ``PREFIXi[k]``.
        """
        if source in known:
            return known[source]
        if source.kind == "plant":
            return f"p_{source.name}"
        if source.kind == "input":
            return f"i_{source.name}"
        i = self.loop.index[source.name]
        k = [p.name for p in self.loop.elements[i].outputs].index(source.port)
        return f"{prefix}{i}[{k}]"

    def states_read(self, i: int) -> set | None:
        """The elements whose state element i's outputs read, or None if they read more."""
        loop, e = self.loop, self.loop.elements[i]
        if e.timed:
            return None
        out = {i} if e.state else set()
        for s, direct in zip(loop.sources[i], self.direct[i], strict=True):
            if not direct:
                continue
            if s.kind != "element":
                return None
            upstream = self.states_read(loop.index[s.name])
            if upstream is None:
                return None
            out |= upstream
        return out
