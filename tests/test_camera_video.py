"""The camera-view video: what it draws, that it decodes frame for frame, that it plays."""

import os

import cv2
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from vservo.analysis.reporting.camera_video import (
    CameraVideoWriter,
    analytic_frame,
    annotate_frame,
    filtered_stderr,
    write_camera_video,
)
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.scene import AddScene, analytic_camera
from vservo.systems.feature_extractor import DiscSearch, find_dark_discs
from vservo.systems.image_recorder import ImageRecorder

T_V = 0.05


def circle_run(n=40, width=640, height=480):
    """Vision instants of a marker going round a circle, measured 1.5 px off its truth."""
    times = T_V * np.arange(n)
    angle = 2 * np.pi * times / (n * T_V)
    marker = np.column_stack([width / 2 + 150 * np.cos(angle),
                              height / 2 + 100 * np.sin(angle)])
    feature = marker + [1.5, -1.0]
    desired = np.tile([width / 2 + 40.3, height / 2 - 20.7], (n, 1))
    return times, marker, feature, desired


def decode(path):
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    return frames


def ring_centre(frame_bgr):
    """Centroid of the green feature ring, found by its colour."""
    b, g, r = (frame_bgr[:, :, i].astype(int) for i in range(3))
    mask = ((g > 120) & (r < 100) & (b < 100)).astype(np.uint8)
    m = cv2.moments(mask, binaryImage=True)
    assert m["m00"] > 20, "no feature ring in the frame"
    return np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])


def test_analytic_frame_puts_the_marker_at_its_feature():
    frame = analytic_frame(320, 240, (100.25, 80.75), radius=6.0)
    disc, = find_dark_discs(frame, DiscSearch(min_area_px=50.0, max_area_px=200.0)).discs
    assert abs(disc.u - 100.25) < 0.05 and abs(disc.v - 80.75) < 0.05


def test_annotation_rings_sit_on_the_feature_and_leave_the_image_elsewhere():
    image = analytic_frame(320, 240, (150.0, 100.0))
    frame = annotate_frame(image, time=0.5, feature=(152.4, 98.6), desired=(200.0, 60.0),
                           trail=[(140.0, 110.0), (146.0, 104.0), (152.4, 98.6)])
    assert np.linalg.norm(ring_centre(frame) - (152.4, 98.6)) < 0.25
    # Far from every drawing, the frame is the image (converted to BGR).
    assert np.array_equal(frame[200:, 250:], image[200:, 250:, ::-1])


def test_analytic_video_has_every_frame_and_its_feature_ring_where_the_feature_was(tmp_path):
    times, marker, feature, desired = circle_run()
    info = write_camera_video(tmp_path / "camera.webm", times, feature, desired,
                              marker=marker, size=(640, 480))
    assert (info.frames, info.width, info.height) == (40, 640, 480)
    assert info.fps == pytest.approx(1 / T_V)
    frames = decode(info.path)
    assert len(frames) == len(times)
    assert frames[0].shape == (480, 640, 3)
    for k in (7, 25):
        assert np.linalg.norm(ring_centre(frames[k]) - feature[k]) < 1.0


def test_rendered_images_are_the_video_background(tmp_path):
    times, marker, feature, desired = circle_run(n=10)
    rng = np.random.default_rng(3)
    corners = rng.integers(100, 150, (10, 2))
    images = []
    for u, v in corners:
        image = np.dstack([np.full((240, 320, 3), 200, np.uint8),
                           np.full((240, 320), 255, np.uint8)])
        image[v:v + 30, u:u + 30, :3] = 20
        images.append(image)
    info = write_camera_video(tmp_path / "rendered.webm", times, feature / 4, desired / 4,
                              images=iter(images), phases=["approach"] * 10,
                              target=(250.0, 200.0))
    frames = decode(info.path)
    assert len(frames) == 10
    for (u, v), frame in zip(corners, frames, strict=True):
        grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY).astype(float)
        assert grey[v + 5:v + 25, u + 5:u + 25].mean() < 40
        assert grey[v + 40:v + 50, u - 40:u - 10].mean() > 180


def test_camera_video_rejects_what_it_cannot_draw(tmp_path):
    times, marker, feature, desired = circle_run(n=5)
    with pytest.raises(ValueError, match=".webm"):
        write_camera_video(tmp_path / "camera.mp4", times, feature, desired, marker=marker,
                           size=(64, 48))
    with pytest.raises(ValueError, match="5 instants but 4 images"):
        write_camera_video(tmp_path / "short.webm", times, feature, desired,
                           images=[analytic_frame(64, 48, m) for m in marker[:4]])
    with pytest.raises(ValueError, match="either the images or the marker"):
        write_camera_video(tmp_path / "none.webm", times, feature, desired)


@pytest.mark.browser
def test_the_video_plays_in_a_browser(browser, tmp_path):
    times, marker, feature, desired = circle_run(n=60)
    write_camera_video(tmp_path / "camera.webm", times, feature, desired, marker=marker,
                       size=(640, 480))
    page_path = tmp_path / "video.html"
    page_path.write_text('<html><body><video id="v" src="camera.webm" muted></video>'
                         "</body></html>")
    page = browser.open(page_path)
    page.evaluate("document.getElementById('v').play()")
    page.wait_for("document.getElementById('v').readyState >= 2")
    start = page.evaluate("document.getElementById('v').currentTime")
    page.wait(0.5)
    assert page.evaluate("document.getElementById('v').currentTime") > start
    assert page.evaluate("document.getElementById('v').videoWidth") == 640
    assert page.evaluate("document.getElementById('v').duration") == pytest.approx(
        60 * T_V, abs=T_V)
    assert page.errors == []


@pytest.mark.rendering
def test_image_recorder_keeps_the_image_of_every_vision_instant():
    scenario = load_scenario("kelly-static")
    builder = DiagramBuilder()
    scene = AddScene(builder, scenario, rendered=True)
    scene.plant.SetDefaultPositions(resolve(scenario).q0)
    truth = builder.AddSystem(analytic_camera(scenario))
    builder.Connect(scene.plant.get_state_output_port(), truth.GetInputPort("state"))
    recorder = builder.AddSystem(ImageRecorder(T_V))
    builder.Connect(scene.sensor.color_image_output_port(), recorder.image_input)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(4 * T_V)
    assert np.allclose(recorder.times, T_V * np.arange(5))
    # The arm falls freely, so the marker moves; each image shows it where it was then.
    last = diagram.GetSubsystemContext(truth, simulator.get_context())
    image = list(recorder.images())[-1]
    assert image.shape == (scenario.camera.height, scenario.camera.width, 3)
    disc, = find_dark_discs(image, resolve(scenario).marker_search).discs
    assert np.hypot(disc.u - truth.GetOutputPort("feature").Eval(last)[0],
                    disc.v - truth.GetOutputPort("feature").Eval(last)[1]) < 0.5
    first = next(recorder.images())
    assert not np.array_equal(first, image)
    recorder.clear()
    assert len(recorder) == 0


def test_writing_a_video_says_nothing_on_stderr(tmp_path, capfd):
    times, marker, feature, desired = circle_run(n=5, width=64, height=48)
    write_camera_video(tmp_path / "quiet.webm", times, feature, desired, marker=marker,
                       size=(64, 48))
    assert len(decode(tmp_path / "quiet.webm")) == 5
    assert capfd.readouterr().err == "", "OpenCV's notice about the VP90 tag is not shown"


def test_only_the_known_notice_is_dropped_from_stderr(capfd):
    notice = (b"OpenCV: FFMPEG: tag 0x30395056/'VP90' is not supported with codec id 166 and "
              b"format 'webm / WebM'\n")
    with filtered_stderr():
        os.write(2, notice)
        os.write(2, b"[webm @ 0x55d0] a real problem\n")
        os.write(2, b"OpenCV: FFMPEG: tag 0x30395056/'VP90' and more\n")
    assert capfd.readouterr().err == ("[webm @ 0x55d0] a real problem\n"
                                      "OpenCV: FFMPEG: tag 0x30395056/'VP90' and more\n")


def test_a_video_that_cannot_be_opened_still_says_so(tmp_path):
    (tmp_path / "folder.webm").mkdir()
    with pytest.raises(RuntimeError, match="cannot write VP9 video.*it is a folder"):
        CameraVideoWriter(tmp_path / "folder.webm", 20.0, 64, 48)
