"""The lifted map assembled from per-block linearisations: what makes large maps fast.

Over one control period T_c the torque is constant, so the linearised plant moves by its
exact zero-order-hold discretisation (Drake's ``DiscreteTimeApproximation`` of the
plant's ``Linearize``); everything else is a static block at a sampling instant,
linearised once by AutoDiffXd (:mod:`vservo.analysis.blocks`): the camera, the outer law
(d desired / d feature, d desired / d state), the inner loop's torque and its integral's
update. The per-period maps are then composed over the N = T_v / T_c periods of one
image with Drake's event semantics: at each instant every hold samples, and the integral
adds the previous period's velocity error, all from the values before the instant; an
image is sampled at k = 0 and reaches the controller at k = L (the latency); then the
torque is computed from the fresh values and held.

The state is [x_plant, z, encoders, vision hold, (latency hold), (image-time state)]:
the same components as the diagram's, in another order (:meth:`ComposedLoop.embed`).
A gain scale k multiplies the outer law's linearisation. For Kelly's and CH's laws that
is exactly scaling K Gamma or the gain (every term of eq. 14-15 and of CH's resolved
rate is proportional to it at an equilibrium), so maps over the gain rescale the outer
block instead of linearising again; for any other law it is a gain k on its output's
deviation, which is what "the largest stable scale of the law" means.
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.framework import PortDataType
from pydrake.systems.primitives import Linearize, LinearSystem

from vservo.analysis.blocks import block_jacobians, update_jacobians

__all__ = ["LoopBlocks", "ComposedLoop", "loop_blocks", "REGULAR"]

REGULAR = -1
"""Step index of a control period without an image event (:meth:`ComposedLoop.step_matrix`)."""


@dc.dataclass
class LoopBlocks:
    """The linearised blocks of a multirate loop at an equilibrium."""

    A_p: np.ndarray
    """Continuous plant, d x_dot / d x."""
    B_p: np.ndarray
    """Continuous plant, d x_dot / d tau."""
    C_h: np.ndarray
    """Camera, d feature / d x_plant."""
    D_f: np.ndarray
    """Outer law, d desired / d feature (at the nominal gain)."""
    D_x: np.ndarray
    """Outer law, d desired / d measured state (at the nominal gain)."""
    D_t: np.ndarray
    """Outer law, d desired / d target (the values, without their derivatives)."""
    T_x: np.ndarray
    """Inner loop, d tau / d measured state."""
    T_d: np.ndarray
    """Inner loop, d tau / d desired."""
    T_z: np.ndarray
    """Inner loop, d tau / d z."""
    Z_d: np.ndarray
    """Integral update, d z_next / d desired."""
    Z_x: np.ndarray
    """Integral update, d z_next / d measured state."""
    Z_z: np.ndarray
    """Integral update, d z_next / d z."""
    held_velocity: bool
    """Whether the outer law runs on the image-time state sample (its output held)."""
    law_jacobians: str = "autodiff"
    """How the outer law's Jacobians were found: ``autodiff``, or ``central differences``
    for a law that does not convert to AutoDiffXd."""


def loop_blocks(handle, context) -> LoopBlocks:
    """Linearise the blocks of a multirate servo diagram at its (equilibrium) context.

    Parameters
    ----------
    handle : ServoDiagram
        A multirate, analytic-camera diagram with an outer law.
    context : Context
        The diagram's context at the operating point.

    """
    plant, robot = handle.plant, handle.robot
    plant_context = handle.context_of(plant, context)
    fixed = plant.CreateDefaultContext()
    fixed.SetTimeStateAndParametersFrom(plant_context)
    for i in range(plant.num_input_ports()):   # the torque, and a user's constant forces
        port = plant.get_input_port(i)
        if port.get_data_type() == PortDataType.kVectorValued and port.HasValue(plant_context):
            port.FixValue(fixed, port.Eval(plant_context))
    actuation = (plant.get_actuation_input_port() if robot is None
                 else plant.get_actuation_input_port(robot))
    state = plant.get_state_output_port() if robot is None else plant.get_state_output_port(robot)
    linear = Linearize(plant, fixed, input_port_index=actuation.get_index(),
                       output_port_index=state.get_index())
    camera = handle.camera_model or handle.truth
    (C_h,), _ = block_jacobians(camera, handle.context_of(camera, context),
                                [camera.GetInputPort("state")], camera.GetOutputPort("feature"))
    law = handle.outer_loop
    target = law.GetInputPort("target")
    (D_f, D_x, D_t), method = block_jacobians(
        law, handle.context_of(law, context),
        [law.GetInputPort("feature"), law.GetInputPort("state"), target],
        law.GetOutputPort("desired"))
    held_velocity = handle.discretisation == "held-velocity"
    if held_velocity:
        n = D_f.shape[0] // 2
        for D in (D_f, D_x, D_t):
            D[n:] = 0.0
    inner = handle.inner_loop
    inner_context = handle.context_of(inner, context)
    inputs = [inner.GetInputPort("state"), inner.GetInputPort("desired")]
    (T_x, T_d, T_z), _ = block_jacobians(inner, inner_context, inputs,
                                         inner.GetOutputPort("torque"), state=True)
    Z_x, Z_d, Z_z = update_jacobians(inner, inner_context, inputs)
    return LoopBlocks(A_p=linear.A(), B_p=linear.B(), C_h=C_h, D_f=D_f, D_x=D_x,
                      D_t=D_t[:, :target.size() // 3], T_x=T_x,
                      T_d=T_d, T_z=T_z, Z_d=Z_d, Z_x=Z_x, Z_z=Z_z,
                      held_velocity=held_velocity, law_jacobians=method)


class ComposedLoop:
    """The lifted map of a loop, from its blocks, for any gain scale, T_v and latency."""

    def __init__(self, blocks: LoopBlocks, T_c: float):
        """Discretise the plant over T_c once."""
        b = self.blocks = blocks
        n_x, n_u = b.B_p.shape
        continuous = LinearSystem(b.A_p, b.B_p, np.zeros((0, n_x)), np.zeros((0, n_u)))
        discrete = DiscreteTimeApproximation(continuous, T_c)
        self.Ad, self.Bd = discrete.A(), discrete.B()
        self.T_c = T_c
        self.n_x, self.n_z, self.n_f = n_x, b.Z_z.shape[0], b.C_h.shape[0]

    def _layout(self, latency: int, vision_input: bool = False):
        sizes = [("plant", self.n_x), ("z", self.n_z), ("encoders", self.n_x),
                 ("vision", self.n_f)]
        if latency > 0:
            sizes.append(("latency", self.n_f))
        if self.blocks.held_velocity:
            sizes.append(("image_state", self.n_x))
        if vision_input:
            sizes.append(("input", self.n_f))
        out, offset = {}, 0
        for name, size in sizes:
            out[name] = slice(offset, offset + size)
            offset += size
        return out, offset

    def step_matrix(self, k: int, *, gain_scale: float = 1.0, latency: int = 0,
                    vision_input: bool = False) -> np.ndarray:
        """The map of the state over the k-th control period of an image (k = 0 samples it).

        ``k = REGULAR`` is any period that neither samples an image nor receives one.

        With ``vision_input`` the state ends with an input slot, constant, which the
        vision hold samples at k = 0 instead of the camera (for the loop broken at the
        vision input, see :meth:`broken_at_vision`).
        """
        b = self.blocks
        D_f, D_x = gain_scale * b.D_f, gain_scale * b.D_x
        idx, n = self._layout(latency, vision_input)
        feature = idx["latency"] if latency > 0 else idx["vision"]
        outer_state = idx["image_state"] if b.held_velocity else idx["encoders"]
        M = np.zeros((n, n))
        # The holds and the integral, from the values before the instant.
        M[idx["encoders"], idx["plant"]] = np.eye(self.n_x)
        desired_pre = np.zeros((D_f.shape[0], n))
        desired_pre[:, feature] = D_f
        desired_pre[:, outer_state] += D_x
        M[idx["z"]] = b.Z_d @ desired_pre
        M[idx["z"], idx["encoders"]] += b.Z_x
        M[idx["z"], idx["z"]] += b.Z_z
        if k == 0:
            if vision_input:
                M[idx["vision"], idx["input"]] = np.eye(self.n_f)
            else:
                M[idx["vision"], idx["plant"]] = b.C_h
        else:
            M[idx["vision"], idx["vision"]] = np.eye(self.n_f)
        if vision_input:
            M[idx["input"], idx["input"]] = np.eye(self.n_f)
        if latency > 0:
            source = idx["vision"] if k == latency else idx["latency"]
            M[idx["latency"], source] = np.eye(self.n_f)
        if b.held_velocity:
            source = idx["plant"] if k == latency else idx["image_state"]
            M[idx["image_state"], source] = np.eye(self.n_x)
        # The torque from the fresh values, held while the plant moves over T_c.
        desired = D_f @ M[feature] + D_x @ M[outer_state]
        torque = b.T_x @ M[idx["encoders"]] + b.T_d @ desired + b.T_z @ M[idx["z"]]
        M[idx["plant"]] = self.Bd @ torque
        M[idx["plant"], idx["plant"]] += self.Ad
        return M

    def Phi(self, steps: int, *, gain_scale: float = 1.0, latency: int = 0,
            vision_input: bool = False) -> np.ndarray:
        """The lifted map over ``steps`` control periods (one image) for a gain scale."""
        if not 0 <= latency < steps:
            raise ValueError(f"latency {latency} must be in [0, {steps})")
        kwargs = dict(gain_scale=gain_scale, latency=latency, vision_input=vision_input)
        regular = self.step_matrix(REGULAR, **kwargs)
        Phi = self.step_matrix(0, **kwargs)
        if latency > 0:
            Phi = self.step_matrix(latency, **kwargs) @ np.linalg.matrix_power(
                regular, latency - 1) @ Phi
        return np.linalg.matrix_power(regular, steps - 1 - latency) @ Phi

    def phi_over_periods(self, max_steps: int, *, gain_scale: float = 1.0):
        """Phi for every number of steps 1 .. max_steps (latency 0), built incrementally."""
        regular = self.step_matrix(REGULAR, gain_scale=gain_scale)
        Phi = self.step_matrix(0, gain_scale=gain_scale)
        out = [Phi]
        for _ in range(max_steps - 1):
            Phi = regular @ Phi
            out.append(Phi)
        return out

    def broken_at_vision(self, steps: int, *, gain_scale: float = 1.0, latency: int = 0):
        """The loop opened where the image enters, as a discrete system over one image.

        x_{k+1} = A x_k + B u_k, y_k = C x_k: the input u_k is the image handed to the
        vision hold at the start of period k instead of the camera's, the output y_k what
        the camera sees then, C_h x_plant. Closing it with u = y gives back :meth:`Phi`.
        Returns (A, B, C).
        """
        idx, n = self._layout(latency)
        extended = self.Phi(steps, gain_scale=gain_scale, latency=latency, vision_input=True)
        A, B = extended[:n, :n], extended[:n, n:]
        C = np.zeros((self.n_f, n))
        C[:, idx["plant"]] = self.blocks.C_h
        return A, B, C

    def continuous_matrix(self, *, gain_scale: float = 1.0) -> np.ndarray:
        """The continuous idealisation [x_plant, z] from the same blocks (no holds)."""
        return self.continuous_system(gain_scale=gain_scale)[0]

    def continuous_system(self, *, gain_scale: float = 1.0):
        """(A, B, C) of the continuous idealisation: input the target, output the feature.

        State [x_plant, z]; the input is the target's value (u_d, v_d for Kelly; I*, J*,
        d_I* for CH), its derivatives held at zero; the output the camera's feature.
        """
        b = self.blocks
        D = gain_scale * (b.D_f @ b.C_h + b.D_x)
        z_rate = (b.Z_d @ D + b.Z_x) / self.T_c
        A = np.block([[b.A_p + b.B_p @ (b.T_x + b.T_d @ D), b.B_p @ b.T_z],
                      [z_rate, (b.Z_z - np.eye(self.n_z)) / self.T_c]])
        D_t = gain_scale * b.D_t
        B = np.vstack([b.B_p @ b.T_d @ D_t, b.Z_d @ D_t / self.T_c])
        C = np.hstack([b.C_h, np.zeros((self.n_f, self.n_z))])
        return A, B, C

    def embed(self, handle, labels: list[str], latency: int = 0) -> np.ndarray:
        """A 0/1 matrix E with x_diagram = E x_composed for the diagram's state labels."""
        idx, n = self._layout(latency)
        holds = handle.holds
        where = {"plant": (handle.plant, 0), "z": (handle.inner_loop, 0),
                 "encoders": (holds.encoders, 0), "vision": (holds.vision, 0)}
        if holds.latency is not None:
            where["latency"] = (holds.latency, _offset(holds.latency, "feature"))
        if holds.image_state is not None:
            where["image_state"] = (holds.image_state, _offset(holds.image_state, "state"))
        E = np.zeros((len(labels), n))
        for part, block in idx.items():
            system, start = where[part]
            for k, i in enumerate(range(block.start, block.stop)):
                E[labels.index(f"{system.get_name()}[{start + k}]"), i] = 1.0
        return E


def _offset(hold, signal: str) -> int:
    """Where ``signal`` starts in the state of a hold of several signals."""
    element = getattr(hold, "element", None)
    if element is not None:
        return element.state.index(f"{signal}[0]")
    return hold.layout[signal].start
