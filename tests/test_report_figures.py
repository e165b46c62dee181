"""The stability report's figures: a map's colours tell stable from unstable at a glance."""

import numpy as np

from vservo.analysis.reporting.figures import RHO_CLIP, RHO_COLOURS, spectral_radius_norm


def colour(rho: float) -> np.ndarray:
    """The RGB colour of a spectral radius in the maps."""
    return np.array(RHO_COLOURS(spectral_radius_norm()(rho))[:3])


def test_the_map_colour_scale_is_centred_on_the_stability_boundary():
    norm = spectral_radius_norm()
    assert norm.vcenter == 1.0 and (norm.vmin, norm.vmax) == (0.0, RHO_CLIP)
    for rho in (0.0, 0.5, 0.9, 0.999):
        stable = colour(rho)
        assert stable[2] > stable[0] + 0.1, f"stable ({rho}) is blue"
    for rho in (1.001, 1.2, 2.0):
        unstable = colour(rho)
        assert unstable[0] > unstable[2] + 0.1, f"unstable ({rho}) is red"
    assert np.linalg.norm(colour(0.9) - colour(1.2)) > 0.35, "0.9 and 1.2 do not look alike"
    assert np.linalg.norm(colour(0.999) - colour(1.001)) > 0.35, "the boundary is a step"
