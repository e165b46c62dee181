"""The certified estimate of kelly-static's continuous loop: proved, and never contradicted."""

import warnings

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from vservo.analysis.basin.certificate import _sos, certify, reduction
from vservo.analysis.stability import setup
from vservo.diagrams.handle import Equilibrium
from vservo.diagrams.scenario import load_scenario


@pytest.fixture(scope="module")
def certificate():
    return certify(load_scenario("kelly-static"))


def test_the_certificate_is_not_empty_and_holds_what_it_says(certificate):
    """A set of its own size, whose image-error bound bounds the states drawn in it, and
    which holds a start 1 px from the target but not one 200 px away."""
    assert certificate.proved and certificate.level > 0
    e_max = np.asarray(certificate.bounds["e_max_px"])
    drawn = certificate.draw(2000, np.random.default_rng(4))
    assert np.all(np.abs(drawn[:, 4:]) <= e_max), (np.abs(drawn[:, 4:]).max(axis=0), e_max)
    loop = certificate.loop
    assert certificate.contains(*loop.state(np.array([0, 0, 0, 0, 1.0, 0])))
    assert not certificate.contains(*loop.state(np.array([0, 0, 0, 0, 200.0, 0])))


def test_the_reduction_maps_a_state_to_itself(certificate):
    rng = np.random.default_rng(3)
    for x in certificate.draw(20, rng):
        again = certificate.loop.reduced(*certificate.loop.state(x))
        np.testing.assert_allclose(again, x, atol=1e-9)


def test_the_certificate_refuses_a_loop_outside_its_setting():
    with pytest.raises(ValueError, match="no friction"):
        reduction(load_scenario("kelly-circle"))


@pytest.mark.slow
def test_every_start_inside_the_certified_set_converges(certificate):
    """No counter-example among 200 starts drawn in the set (z, qtilde_dot, e all free)."""
    s = setup(load_scenario("kelly-static"))
    handle = s.build("continuous")
    loop = certificate.loop
    rng = np.random.default_rng(22)
    starts = certificate.draw(200, rng)
    tolerance = s.scenario.simulation.basin.tolerance_px
    for x in starts:
        q, qdot, z = loop.state(x)
        context = handle.diagram.CreateDefaultContext()
        handle.set_equilibrium(context, Equilibrium(q=q, z=z))
        handle.plant.SetVelocities(handle.context_of(handle.plant, context), qdot)
        simulator = Simulator(handle.diagram, context)
        ApplySimulatorConfig(s.scenario.simulation.simulator, simulator)
        simulator.Initialize()
        simulator.AdvanceTo(1.0)
        state = handle.plant.GetPositionsAndVelocities(handle.context_of(handle.plant, context))
        image = loop.image(state[:2])
        assert np.linalg.norm(loop.target - image) < tolerance / 4, x
        assert np.max(np.abs(state[2:])) < 0.05, x


def test_a_form_that_is_not_finite_proves_nothing_and_warns_of_nothing():
    # A J box unbounded at some level (near the singularity) gives forms with inf: the
    # level is not certified, without NaN arithmetic on the way.
    forms = [np.full((8, 8), np.inf), np.eye(8)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _sos(forms, [np.zeros((8, 8))] * 2, "clarabel") is None


def test_an_unstable_lifted_map_gives_no_sampled_estimate():
    """rho(Phi) >= 1: no discrete Lyapunov function exists, so no level and no samples
    (an indefinite P once gave a level and samples 'below it')."""
    from vservo.analysis.basin.sampled import sampled_estimate

    estimate = sampled_estimate(load_scenario("kelly-static", ["controller.K=[5000, 5000]"]))
    assert estimate.spectral_radius > 1
    assert estimate.level == 0 and estimate.samples == 0 and estimate.inside == 0
