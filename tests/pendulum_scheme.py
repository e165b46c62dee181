"""The test scheme of tests/test_own_scheme.py: a one-joint pendulum driven to an image column.

A proportional image law on a one-joint arm, defined outside vservo with its kit alone
(``vservo.schemes``) and registered on import (``SCHEME``); a sweep's workers import this
file to know the scheme too. It supplies its loop, its rest point and its gain; vservo's
shared code builds, runs, analyses, sweeps and reports it.
"""

import dataclasses as dc

import numpy as np

from vservo.schemes import (
    ANY,
    POSITIVE,
    CameraConfig,
    Element,
    Equilibrium,
    FaultConfig,
    InnerLoopGains,
    Kernel,
    Loop,
    LoopSetting,
    Port,
    RobotConfig,
    Scheme,
    SimulationConfig,
    StaticTarget,
    TimingConfig,
    add_inner_loop,
    add_outer_law,
    ch_project,
    check_fields,
    register_scheme,
    resolve,
    sensing,
    target_element,
    within,
)

PENDULUM = """<?xml version="1.0"?>
<robot name="pendulum"><link name="base"/>
<link name="arm"><inertial><origin xyz="0 -0.2 0"/><mass value="1.5"/>
<inertia ixx="0.02" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="hinge" type="revolute"><parent link="base"/><child link="arm"/>
<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="30"/>
<dynamics damping="0.2"/></joint>
<frame name="tip" link="arm" xyz="0 -0.4 0"/></robot>
"""


@dc.dataclass
class PendulumScenario:
    """A one-joint arm whose marker a proportional image law drives to a column u*."""

    kind: str = "pendulum-column"
    name: str = ""
    description: str = ""
    robot: RobotConfig = dc.field(default_factory=RobotConfig)
    camera: CameraConfig = dc.field(default_factory=CameraConfig)
    inner_loop: InnerLoopGains = dc.field(default_factory=InnerLoopGains)
    timing: TimingConfig = dc.field(default_factory=TimingConfig)
    simulation: SimulationConfig = dc.field(default_factory=SimulationConfig)
    faults: FaultConfig = dc.field(default_factory=FaultConfig)
    gain: float = within(POSITIVE, 2.0)
    """The law's gain (1/s): du/dt = gain (u* - u)."""
    column_px: float = within(ANY, 300.0)
    """The target column u* (px)."""

    def marker_depth_range(self, at_start):
        """The marker's distance along the optical axis (m): its depth at q(0)."""
        return at_start, at_start

    def validate(self) -> None:
        """Check the sections."""
        check_fields(self)
        self.robot.validate()
        self.camera.validate()
        self.inner_loop.validate(1)
        self.timing.validate()
        self.simulation.validate()


class _ColumnLaw(Kernel):
    """qdot_d = gain (u* - u) / (du/dq at q(0)): a proportional law on one image row."""

    def __init__(self, gain, slope):
        self.gain, self.slope = gain, slope

    def output(self, instant, x, u, scratch):
        feature, _, target = u
        return [[self.gain * (target[0] - feature[0]) / self.slope, 0.0 * feature[0]]]


class PendulumScheme(Scheme):
    """The scheme: its schema, its loop's elements, its rest point."""

    kind = "pendulum-column"
    schema = PendulumScenario
    analysable = True
    metrics = {"final_feature_error_px": "image error at the end (px)"}

    def _slope(self, setup) -> float:
        model, camera, q0 = setup.true_model, setup.truth, setup.q0

        def u(q):
            P = model.position(q, model.params.tool_frame)
            return (P @ camera.H - camera.C_H) / (P @ camera.a - camera.C_a)

        return float((u(q0 + 1e-6) - u(q0 - 1e-6)) / 2e-6)

    def loop(self, setup, sampling) -> Loop:
        """The loop from vservo's shared parts and the column law."""
        discretisation = "held-feature" if sampling == "multirate" else "continuous"
        setting = LoopSetting(setup=setup, discretisation=discretisation)
        parts = sensing(setting, sampling=sampling)
        scenario, slope = setup.scenario, self._slope(setup)
        law = Element("outer_loop", inputs=(Port("feature", 2), Port("state", 2),
                                            Port("target", 6)),
                      outputs=(Port("desired", 2),), direct=frozenset({"feature", "target"}),
                      kernel=lambda T: _ColumnLaw(scenario.gain, slope))
        desired = add_outer_law(parts, law, target_element(StaticTarget(self.goal(scenario))))
        add_inner_loop(parts, desired)
        return parts.loop({**parts.exports(), "target": parts.goal, "desired": desired})

    def _rest(self, scenario):
        """q* with u(q*) = u*, and the image (u*, v*) there."""
        setup = resolve(scenario)
        scenario, model, camera = setup.scenario, setup.true_model, setup.truth
        q = setup.q0
        slope = self._slope(setup)
        for _ in range(50):   # Newton on u(q) = u* (the slope of q(0): linear convergence)
            image = ch_project(model.position(q, model.params.tool_frame), camera)
            if abs(scenario.column_px - image[0]) < 1e-10:
                return model, q, [float(x) for x in image]
            q = q + (scenario.column_px - image[0]) / slope
        raise ValueError(f"no rest point near q(0) images the column {scenario.column_px} px")

    def goal(self, scenario):
        """The target: the column u*, at the row v* the marker has there."""
        return self._rest(scenario)[2]

    def equilibrium(self, scenario, task) -> Equilibrium:
        truth, q, _ = self._rest(scenario)   # at rest Kelly eq. 8 gives M_c Kp z + g_c = g
        controller = resolve(scenario).controller_model
        z = np.linalg.solve(controller.mass_matrix(q) * np.asarray(scenario.inner_loop.Kp),
                            truth.gravity(q) - controller.gravity(q))
        return Equilibrium(q=q, z=z)

    def nominal_gain(self, scenario):
        return np.array([scenario.gain])


SCHEME = register_scheme(PendulumScheme(), replace=True)
"""Registered when the module is imported: in a sweep's workers too, which import it."""
