"""One rendered view of a scenario at a configuration, with the feature found in it.

The snapshot diagram is the scenario's scene with the rendered camera; the analytic
camera (:attr:`~vservo.diagrams.resolve.Setup.marker_image`) gives the projection beside it, so
that the extracted feature and the projection can be compared. With
``camera.distortion`` the rendered image goes through the lens, as in the loops.
"""

import dataclasses as dc

import cv2
import numpy as np
from pydrake.systems.framework import DiagramBuilder

from vservo.diagrams.resolve import resolve
from vservo.diagrams.scene import AddScene, lens_image
from vservo.systems.feature_extractor import find_dark_discs

__all__ = ["Snapshot", "MakeSnapshotDiagram", "Snapshotter", "take_snapshot", "annotate"]


@dc.dataclass
class Snapshot:
    """A rendered image and what is seen in it."""

    image: np.ndarray
    """The colour image, RGBA (H, W, 4)."""
    detected: np.ndarray | None
    """The marker's extracted centroid [u, v] (pixels), None if not visible."""
    analytic: np.ndarray
    """The marker's analytic projection [u, v] (pixels)."""


def MakeSnapshotDiagram(scenario):
    """Return (diagram, scene, image): the scene with its rendered camera, and the image.

    ``scenario`` is a checked scenario or its set-up. ``image`` is the output port of the
    camera's image: the render, through the lens if the camera distorts.
    """
    setup = resolve(scenario)
    builder = DiagramBuilder()
    scene = AddScene(builder, setup, rendered=True)
    image = lens_image(builder, setup.camera, scene.sensor)
    diagram = builder.Build()
    diagram.set_name(f"{setup.scenario.name}_snapshot")
    return diagram, scene, image


class Snapshotter:
    """Renders many configurations of one scenario with one diagram (for tests, benchmarks)."""

    def __init__(self, scenario):
        """Build the snapshot diagram of ``scenario`` (or its set-up) once."""
        setup = resolve(scenario)
        self.diagram, self.scene, self.image = MakeSnapshotDiagram(setup)
        self.projection = setup.marker_image
        self.context = self.diagram.CreateDefaultContext()
        self.search = setup.marker_search
        self.plant_context = self.scene.plant.GetMyContextFromRoot(self.context)
        self.sensor_context = self.scene.sensor.GetMyContextFromRoot(self.context)
        self.image_context = self.image.get_system().GetMyContextFromRoot(self.context)

    def __call__(self, q) -> Snapshot:
        """Render at configuration ``q``; find the marker nearest its projection."""
        self.scene.plant.SetPositions(self.plant_context, np.asarray(q, dtype=float))
        image = np.array(self.image.Eval(self.image_context).data)
        analytic = self.projection(q)
        discs = find_dark_discs(image, self.search).discs
        detected = None
        if discs:
            best = min(discs, key=lambda d: (d.u - analytic[0]) ** 2 + (d.v - analytic[1]) ** 2)
            detected = np.array([best.u, best.v])
        return Snapshot(image=image, detected=detected, analytic=np.array(analytic))


def take_snapshot(scenario, q) -> Snapshot:
    """Render the scenario's camera view at ``q`` and measure the marker in it."""
    return Snapshotter(scenario)(q)


def annotate(snapshot: Snapshot) -> np.ndarray:
    """Return a BGR copy of the image, detected feature and projection drawn on it.

    The detected feature is a green cross, the analytic projection a red circle.
    """
    bgr = cv2.cvtColor(snapshot.image, cv2.COLOR_RGBA2BGR)
    u, v = snapshot.analytic
    cv2.circle(bgr, (round(u), round(v)), 16, (0, 0, 255), 1, cv2.LINE_AA)
    if snapshot.detected is not None:
        u, v = snapshot.detected
        cv2.drawMarker(bgr, (round(u), round(v)), (0, 170, 0), cv2.MARKER_CROSS, 28, 1,
                       cv2.LINE_AA)
    return bgr
