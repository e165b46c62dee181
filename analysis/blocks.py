"""Per-block linearisations: Jacobians of one system's output or update, by AutoDiffXd.

Drake's ``Linearize`` takes one input port; the controllers here have several, so a
block is converted to AutoDiffXd (the same scalar conversion ``Linearize`` uses), its
inputs and state are given derivative seeds, and the output's gradient is split back
per input. A block that does not convert (a user's plain LeafSystem) is differentiated
by central differences of its double evaluation instead, and says so.
"""

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff

from vservo.systems.errors import NoAutoDiffError, autodiff_copy

__all__ = ["block_jacobians", "update_jacobians", "central_jacobian", "DIFFERENCE_STEP"]

DIFFERENCE_STEP = 1e-6
"""Relative step of the central differences for a block that does not convert."""


def central_jacobian(f, x0, step: float = DIFFERENCE_STEP) -> np.ndarray:
    """D f / d x at ``x0`` by central differences, each x_i moved by +-step max(1, |x_i|)."""
    x0 = np.asarray(x0, dtype=float)
    columns = []
    for k in range(len(x0)):
        h = step * max(1.0, abs(x0[k]))
        e = np.zeros_like(x0)
        e[k] = h
        columns.append((np.asarray(f(x0 + e)) - np.asarray(f(x0 - e))) / (2 * h))
    return np.column_stack(columns)


def _seeded_context(system, context, ports, seed_state: bool):
    """An AutoDiff copy of ``system`` and ``context`` with seeds on inputs (and state)."""
    ad = autodiff_copy(system)
    ad_context = ad.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    values = [system.get_input_port(p.get_index()).Eval(context) for p in ports]
    sizes = [len(v) for v in values]
    state = (context.get_discrete_state_vector().CopyToVector()
             if seed_state and context.num_discrete_state_groups() else np.zeros(0))
    seeds = InitializeAutoDiff(np.concatenate([*values, state])).flatten()
    offset = 0
    for port, size in zip(ports, sizes, strict=True):
        ad.get_input_port(port.get_index()).FixValue(ad_context, seeds[offset:offset + size])
        offset += size
    for i in range(system.num_input_ports()):
        if i not in [p.get_index() for p in ports]:
            value = system.get_input_port(i).Eval(context)
            ad.get_input_port(i).FixValue(ad_context, [AutoDiffXd(float(v)) for v in value])
    if state.size:
        ad_context.SetDiscreteState(seeds[offset:])
    return ad, ad_context, sizes + ([state.size] if state.size else [])


def _split(gradient, sizes):
    out, offset = [], 0
    for size in sizes:
        out.append(gradient[:, offset:offset + size])
        offset += size
    return out


def block_jacobians(system, context, ports, output_port, *, state: bool = False):
    """D output / d input for each of ``ports`` (and d output / d discrete state).

    Parameters
    ----------
    system : LeafSystem
        A scalar-convertible system.
    context : Context
        Its context at the operating point, with every input connected or fixed.
    ports : sequence of InputPort
        The inputs to differentiate with respect to.
    output_port : OutputPort
        The output differentiated.
    state : bool
        Also differentiate with respect to the discrete state (appended last).

    Returns
    -------
    list of ndarray
        One Jacobian per port (and the state one last).
    str
        ``autodiff``, or ``central differences`` for a block that does not convert.

    """
    try:
        ad, ad_context, sizes = _seeded_context(system, context, ports, state)
    except NoAutoDiffError:
        return _differences(system, context, ports, output_port, state), "central differences"
    value = ad.get_output_port(output_port.get_index()).Eval(ad_context)
    return _split(ExtractGradient(value), sizes), "autodiff"


def _differences(system, context, ports, output_port, state: bool):
    """D output / d input (and d / d discrete state) by central differences in double."""
    trial = system.CreateDefaultContext()
    trial.SetTimeStateAndParametersFrom(context)
    for i in range(system.num_input_ports()):
        port = system.get_input_port(i)
        if port.HasValue(context):
            port.FixValue(trial, port.Eval(context).copy())
    values = [system.get_input_port(p.get_index()).Eval(context).copy() for p in ports]
    if state and context.num_discrete_state_groups():
        values.append(context.get_discrete_state_vector().CopyToVector())
    sizes = [len(v) for v in values]
    x0 = np.concatenate(values)

    def evaluate(x):
        for port, part in zip(ports, _split(x[np.newaxis, :], sizes), strict=False):
            system.get_input_port(port.get_index()).FixValue(trial, part[0])
        if len(sizes) > len(ports):
            trial.SetDiscreteState(x[-sizes[-1]:])
        return output_port.Eval(trial).copy()

    return _split(central_jacobian(evaluate, x0), sizes)


def update_jacobians(system, context, ports):
    """D x_next / d input for each of ``ports`` and d x_next / d x of the periodic update."""
    ad, ad_context, sizes = _seeded_context(system, context, ports, True)
    update = ad.EvalUniquePeriodicDiscreteUpdate(ad_context).get_vector().CopyToVector()
    return _split(ExtractGradient(update), sizes)
