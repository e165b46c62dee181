"""Joint encoders: PUMA 560 resolution, quantisation, the encoders' element."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff

from vservo.systems.element import Instant
from vservo.systems.element_block import ElementSystem
from vservo.systems.encoders import (
    PUMA560_COUNTS_PER_DEGREE,
    count_size,
    encoder_element,
    puma560_count_sizes,
    quantise,
)
from vservo.systems.robots import load_parameters

SEED = 5
PERIOD = 1e-3


@pytest.fixture(scope="module")
def puma():
    return load_parameters("puma560")


def test_published_counts_per_degree_match_the_toolbox_gear_ratios(puma):
    published = np.radians(1.0 / np.array(PUMA560_COUNTS_PER_DEGREE))
    np.testing.assert_allclose(puma560_count_sizes(puma), published, rtol=2e-4)


def test_count_size_is_one_motor_count_at_the_joint():
    assert count_size(1000, -62.6111) == pytest.approx(2 * math.pi / 62611.1, rel=1e-15)


def test_quantised_angles_are_whole_counts_within_half_a_count(puma):
    rng = np.random.default_rng(SEED)
    counts = puma560_count_sizes(puma)
    q = rng.uniform(-3.0, 3.0, (500, 6))
    q_hat = quantise(q, counts)
    steps = q_hat / counts
    np.testing.assert_allclose(steps, np.round(steps), rtol=0, atol=1e-6)
    assert np.all(np.abs(q_hat - q) <= counts / 2 + 1e-15)


def test_quantise_in_autodiff_has_the_value_quantised_and_the_identity_slope(puma):
    counts = puma560_count_sizes(puma)
    q = np.array([0.1, -0.7, 1.3, 2.0, -0.4, 0.9])
    out = quantise(InitializeAutoDiff(q).flatten(), counts)
    np.testing.assert_array_equal([x.value() for x in out], quantise(q, counts))
    np.testing.assert_array_equal(ExtractGradient(out), np.eye(6))


def read(element, x, noise=None, T=float):
    """The element's reading of [q, qdot] = x at a control instant (its update)."""
    kernel = element.kernel(T)
    u = [list(x)] + ([list(noise)] if noise is not None else [])
    return kernel.update(Instant(t=0.0, step=0), [], u, [])


def test_the_encoders_read_whole_counts_and_pass_the_velocities(puma):
    counts = puma560_count_sizes(puma)
    rng = np.random.default_rng(SEED)
    element = encoder_element(6, counts=counts)
    for _ in range(50):
        x = np.concatenate([rng.uniform(-3.0, 3.0, 6), rng.normal(0, 2, 6)])
        reading = np.array(read(element, x))
        np.testing.assert_array_equal(reading[:6], quantise(x[:6], counts))
        np.testing.assert_array_equal(reading[6:], x[6:])


def test_a_reading_halfway_between_counts_rounds_as_quantise_does(puma):
    """The double reading (Python's round) and quantise (NumPy's) agree, ties included."""
    counts = puma560_count_sizes(puma)
    element = encoder_element(6, counts=counts)
    for k in (0.5, 1.5, 2.5, -0.5, -3.5, 1e4 + 0.5):
        x = np.concatenate([k * counts, np.zeros(6)])
        np.testing.assert_array_equal(read(element, x)[:6], quantise(x[:6], counts))
        as_autodiff = read(element, [AutoDiffXd(v) for v in x], T=AutoDiffXd)
        np.testing.assert_array_equal([v.value() for v in as_autodiff[:6]],
                                      quantise(x[:6], counts))


def test_encoder_noise_is_added_before_the_counts(puma):
    counts = puma560_count_sizes(puma)
    x = np.concatenate([np.full(6, 0.3), np.ones(6)])
    draws = np.concatenate([np.full(6, 2.0), np.full(6, 9.0)])   # the last six unused
    reading = read(encoder_element(6, counts=counts, noise_sd=1e-3), x, draws)
    np.testing.assert_array_equal(reading[:6], quantise(x[:6] + 2e-3, counts))
    np.testing.assert_array_equal(reading[6:], x[6:])


def test_encoders_convert_to_autodiff_with_identity_slopes(puma):
    counts = puma560_count_sizes(puma)
    encoders = ElementSystem(encoder_element(6, counts=counts), PERIOD).ToAutoDiffXd()
    context = encoders.CreateDefaultContext()
    x = np.array([0.1, 0.7, -1.2, 0.3, 0.5, -0.2, 0.05, -0.02, 0.01, 0.3, -0.2, 0.004])
    encoders.GetInputPort("state").FixValue(context, InitializeAutoDiff(x).flatten())
    encoders.ExecuteInitializationEvents(context)
    out = encoders.GetOutputPort("state").Eval(context)
    np.testing.assert_array_equal(ExtractValue(out).ravel()[:6], quantise(x[:6], counts))
    np.testing.assert_allclose(ExtractGradient(out), np.eye(12), rtol=0, atol=1e-9)


def test_bad_count_sizes_are_one_clear_error():
    with pytest.raises(ValueError, match="encoder count sizes must be positive finite"):
        encoder_element(2, counts=[1e-5, 0.0])
    with pytest.raises(ValueError, match="one per joint"):
        encoder_element(2, counts=[1e-5])
