"""The lifted map of a multirate loop over one vision period, Phi = dx(t0 + T_v) / dx(t0).

Drake's ``Linearize`` refuses a continuous plant beside several discrete groups; over one
hyperperiod T_v, though, the multirate loop is a map x(t0^-) -> x(t0 + T_v^-) of the
full diagram state (the plant's continuous state and every hold and integrator), and
its Jacobian at an equilibrium decides stability: spectral radius below 1. It is
computed here by simulating the same diagram in AutoDiffXd over one period, and, as a
check, by central differences of the double simulation.
"""

import dataclasses as dc

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    InitializeParams,
    Simulator,
    Simulator_,
    SimulatorConfig,
)

from vservo.analysis.blocks import central_jacobian
from vservo.systems.errors import autodiff_copy

__all__ = [
    "FROM_THIS_STATE",
    "LiftedMap",
    "analysis_integrator",
    "get_state",
    "set_state",
    "state_labels",
    "lifted_map_autodiff",
    "lifted_map_differences",
    "spectral_radius",
    "to_continuous",
]


FROM_THIS_STATE = InitializeParams(suppress_initialization_events=True)
"""Start a simulation from the context's state as it is: the lifted map is of that state,
and a diagram's initialization events (which the handle's priming has run) must not
overwrite it."""


def analysis_integrator(T_c: float) -> SimulatorConfig:
    """Fixed-step RK3 at T_c / 4: its error over one period is far below the checks' 1e-6."""
    return SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=T_c / 4,
                           use_error_control=False)


@dc.dataclass
class LiftedMap:
    """Phi and the labels of the state it acts on."""

    Phi: np.ndarray
    """The Jacobian of the state after one period with respect to the state before."""
    labels: list[str]
    """What each state component is (``system[i]``)."""
    period: float
    """The period T_v (s)."""

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of Phi."""
        return np.linalg.eigvals(self.Phi)

    @property
    def spectral_radius(self) -> float:
        """Largest |eigenvalue|: the loop is stable when it is below 1."""
        return spectral_radius(self.Phi)


def spectral_radius(M: np.ndarray) -> float:
    """Largest modulus of the eigenvalues of M."""
    return float(np.max(np.abs(np.linalg.eigvals(M)))) if M.size else 0.0


def to_continuous(mu: np.ndarray, period: float) -> np.ndarray:
    """Map eigenvalues of a period-T map to continuous time, log(mu) / T (zeros dropped)."""
    mu = np.asarray(mu)
    mu = mu[np.abs(mu) > 1e-12]
    return np.log(mu.astype(complex)) / period


def get_state(context) -> np.ndarray:
    """The whole state of a diagram context: continuous, then each discrete group."""
    parts = [context.get_continuous_state_vector().CopyToVector()]
    parts += [context.get_discrete_state(i).CopyToVector()
              for i in range(context.num_discrete_state_groups())]
    return np.concatenate(parts)


def set_state(context, x) -> None:
    """Set the whole state of a diagram context (the order of :func:`get_state`)."""
    nc = context.num_continuous_states()
    context.SetContinuousState(x[:nc])
    offset = nc
    for i in range(context.num_discrete_state_groups()):
        size = context.get_discrete_state(i).size()
        context.SetDiscreteState(i, x[offset:offset + size])
        offset += size


def state_labels(diagram) -> list[str]:
    """A name, ``system[k]``, for every component of :func:`get_state` of ``diagram``.

    A diagram's context holds its subsystems' continuous states in subsystem order, then
    their discrete groups in the same order.
    """
    continuous, discrete = [], []
    for system in diagram.GetSystems():
        context = system.CreateDefaultContext()
        name = system.get_name()
        continuous += [f"{name}[{k}]" for k in range(context.num_continuous_states())]
        sizes = [context.get_discrete_state(g).size()
                 for g in range(context.num_discrete_state_groups())]
        discrete += [f"{name}[{k}]" for k in range(sum(sizes))]
    labels = continuous + discrete
    expected = len(get_state(diagram.CreateDefaultContext()))
    if len(labels) != expected:
        raise RuntimeError(f"{len(labels)} state labels for {expected} states")
    return labels


def lifted_map_autodiff(diagram, context, period: float, config: SimulatorConfig) -> LiftedMap:
    """Phi by simulating the diagram in AutoDiffXd over one period from ``context``.

    ``context`` (double, at t0 = 0) is the operating point; the diagram must convert to
    AutoDiffXd (analytic camera): a NoAutoDiffError says it does not.
    """
    ad = autodiff_copy(diagram)
    ad_context = ad.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    x0 = get_state(context)
    set_state(ad_context, InitializeAutoDiff(x0).flatten())
    simulator = Simulator_[AutoDiffXd](ad, ad_context)
    ApplySimulatorConfig(config, simulator)
    simulator.Initialize(FROM_THIS_STATE)
    simulator.AdvanceTo(period)
    Phi = ExtractGradient(get_state(simulator.get_context()))
    return LiftedMap(Phi=Phi, labels=state_labels(diagram), period=period)


def lifted_map_differences(diagram, context, period: float, config: SimulatorConfig, *,
                           step: float = 1e-6) -> LiftedMap:
    """Phi by central differences of the double simulation (a check of the AutoDiff one).

    Each state component is moved by +-step times max(1, |x_i|).
    """
    def one_period(x):
        trial = context.Clone()
        set_state(trial, x)
        simulator = Simulator(diagram, trial)
        ApplySimulatorConfig(config, simulator)
        simulator.Initialize(FROM_THIS_STATE)
        simulator.AdvanceTo(period)
        return get_state(simulator.get_context())

    return LiftedMap(Phi=central_jacobian(one_period, get_state(context), step),
                     labels=state_labels(diagram), period=period)
