"""Classical views of the linearised loops, with python-control.

The continuous idealisation (target in, feature out) gives poles, damping and step
responses; the multirate loop broken at the vision input -- a discrete system at T_v
from the image handed to the controller to the image the camera takes next -- gives
gain and phase margins, loop at a time (one image axis opened, the others closed).
"""

import dataclasses as dc

import control
import numpy as np

from vservo.analysis.composed import ComposedLoop

__all__ = ["continuous_lti", "vision_loop_lti", "LoopMargins", "loop_margins", "damping"]


def continuous_lti(composed: ComposedLoop, *, gain_scale: float = 1.0) -> control.StateSpace:
    """The continuous idealisation as a python-control StateSpace (target -> feature)."""
    A, B, C = composed.continuous_system(gain_scale=gain_scale)
    return control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])))


def vision_loop_lti(composed: ComposedLoop, steps: int, *, gain_scale: float = 1.0,
                    latency: int = 0) -> control.StateSpace:
    """The multirate loop broken at the vision input, discrete with dt = T_v."""
    A, B, C = composed.broken_at_vision(steps, gain_scale=gain_scale, latency=latency)
    return control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])), dt=steps * composed.T_c)


@dc.dataclass
class LoopMargins:
    """Stability margins of one image axis of the loop broken at the vision input."""

    axis: int
    """0 for u (I), 1 for v (J)."""
    closed_loop_stable: bool
    """Whether the loop with every axis closed is stable: margins mean nothing if not."""
    gain_margin: float
    """Factor by which the loop gain can grow before instability (inf if none)."""
    gain_reduction_margin: float | None
    """Factor (< 1) to which the loop gain can shrink before instability, for a
    conditionally stable loop; None when lowering the gain never destabilises it."""
    phase_margin_deg: float
    """Phase that can be lost before instability (deg; inf if no gain crossover)."""
    phase_crossover_rad_s: float
    """Phase crossover frequency, where the gain margin is read (rad/s; nan if none)."""
    gain_crossover_rad_s: float
    """Gain crossover frequency, where |L| = 1 and the phase margin is read (rad/s; nan
    if none)."""


def loop_margins(open_loop: control.StateSpace) -> list[LoopMargins]:
    """Loop-at-a-time margins: each image axis broken while the others stay closed.

    The loop closes with the camera's image fed back as it is (u = y): in python-control's
    negative-feedback convention that is L = -G, so the margins are those of -G for the
    broken axis, with the other axes' u = y folded into the state matrix. Every phase
    crossing counts: the gain margin is the nearest one above 1, the reduction margin the
    nearest one below 1 (a conditionally stable loop).
    """
    out = []
    A, B, C = open_loop.A, open_loop.B, open_loop.C
    stable = bool(np.max(np.abs(np.linalg.eigvals(A + B @ C)), initial=0.0) < 1.0)
    for i in range(open_loop.ninputs):
        others = [j for j in range(open_loop.ninputs) if j != i]
        closed = A + B[:, others] @ C[others, :]
        channel = -control.ss(closed, B[:, [i]], C[[i], :], 0.0, dt=open_loop.dt)
        out.append(_margins(i, channel, stable))
    return out


def _margins(axis: int, channel: control.StateSpace, stable: bool) -> LoopMargins:
    """Margins of one discrete channel, on a frequency grid up to and with Nyquist.

    The loop's integrator (a pole at z = 1) makes python-control report spurious phase
    crossings at w = 0, so the response is taken on a grid from 1e-3 of Nyquist; a
    crossing exactly at Nyquist, where python-control's search does not look, is where
    a sampled loop often loses stability: L(-1) real and negative gives 1 / |L(-1)|.
    """
    nyquist = np.pi / channel.dt
    w = np.geomspace(1e-3 * nyquist, nyquist, 4000)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.frd(channel, w),
                                                       returnall=True)
    crossings = [(float(g), float(f))
                 for g, f in zip(np.atleast_1d(gm), np.atleast_1d(wpc), strict=True)
                 if np.isfinite(g) and g > 0]
    at_nyquist = complex(channel(np.exp(1j * np.pi)))
    if at_nyquist.real < 0 and abs(at_nyquist.imag) < 1e-9 * abs(at_nyquist):
        crossings.append((1.0 / abs(at_nyquist), nyquist))
    above = [c for c in crossings if c[0] > 1]
    below = [c[0] for c in crossings if c[0] < 1]
    gain, crossing = min(above) if above else (np.inf, np.nan)
    phases, unit_gains = np.atleast_1d(pm), np.atleast_1d(wgc)
    nearest = int(np.argmin(phases)) if phases.size else None
    phase = np.inf if nearest is None else float(phases[nearest])
    return LoopMargins(axis=axis, closed_loop_stable=stable, gain_margin=float(gain),
                       gain_reduction_margin=max(below) if below else None,
                       phase_margin_deg=phase, phase_crossover_rad_s=float(crossing),
                       gain_crossover_rad_s=np.nan if nearest is None
                       else float(unit_gains[nearest]))


def damping(system: control.StateSpace):
    """Natural frequencies, damping ratios and poles (python-control ``damp``)."""
    wn, zeta, poles = control.damp(system, doprint=False)
    return np.asarray(wn), np.asarray(zeta), np.asarray(poles)
