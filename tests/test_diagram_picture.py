"""The diagram as a picture, and the check for blocks and ports left with Drake's names."""

import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Saturation, ZeroOrderHold

from vservo.analysis.reporting.diagram_picture import (
    DefaultName,
    default_names,
    diagram_graphviz,
    render_diagram,
)
from vservo.diagrams.kelly import MakeKellyDiagram
from vservo.diagrams.scenario import load_scenario

DEFAULT_PORT = re.compile(r"^[uy]\d+$")
MEMORY_NAME = re.compile(r"^drake/.+@[0-9a-f]+$")


class Source(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("angle", 1, lambda c, out: out.SetFromVector([0.5]))


def named_pair(builder):
    """A named source feeding a named hold, every port named."""
    source = builder.AddSystem(Source())
    source.set_name("source")
    hold = builder.AddSystem(ZeroOrderHold(0.1, 1))
    hold.set_name("hold")
    builder.Connect(source.get_output_port(), hold.get_input_port())
    return hold


def test_named_systems_with_named_ports_have_no_default_names():
    builder = DiagramBuilder()
    hold = named_pair(builder)
    builder.ExportOutput(hold.get_output_port(), "held")
    diagram = builder.Build()
    diagram.set_name("pair")
    assert default_names(diagram_graphviz(diagram)) == []


def test_unnamed_blocks_and_ports_are_listed():
    builder = DiagramBuilder()
    hold = named_pair(builder)
    saturation = builder.AddSystem(Saturation([-1.0], [1.0]))
    builder.Connect(hold.get_output_port(), saturation.get_input_port())
    inner = DiagramBuilder()
    inner.AddSystem(ZeroOrderHold(0.1, 1))
    builder.AddSystem(inner.Build())
    diagram = builder.Build()
    diagram.set_name("pair")
    found = default_names(diagram_graphviz(diagram))
    assert found == [DefaultName("system", "Diagram"), DefaultName("system", "Saturation"),
                     DefaultName("port", "Saturation", "u0"),
                     DefaultName("port", "Saturation", "y0"),
                     DefaultName("system", "ZeroOrderHold")]
    assert str(found[2]) == "port u0 of Saturation"
    # At depth 1 the nested diagram is one block: what is inside it is not drawn.
    assert default_names(diagram_graphviz(diagram, max_depth=1)) == [
        DefaultName("system", "Saturation"), DefaultName("port", "Saturation", "u0"),
        DefaultName("port", "Saturation", "y0"), DefaultName("system", "Diagram")]


def test_render_writes_svg_and_png(tmp_path):
    builder = DiagramBuilder()
    named_pair(builder)
    diagram = builder.Build()
    diagram.set_name("pair")
    svg = render_diagram(diagram, tmp_path / "pair.svg")
    text = " ".join(ET.parse(svg).getroot().itertext())
    assert "name=source" in text and "name=hold" in text and "angle" in text
    png = cv2.imread(str(render_diagram(diagram, tmp_path / "pair.png")))
    assert png is not None and png.shape[0] > 50 and png.shape[1] > 100
    with pytest.raises(ValueError, match=".svg or .png"):
        render_diagram(diagram, tmp_path / "pair.pdf")


def test_kelly_diagram_check_agrees_with_drake():
    """The check finds exactly what Drake's own names say (whether or not the lead has named
    them all yet: that is the Kelly diagram's test)."""
    diagram = MakeKellyDiagram(load_scenario("kelly-static"), camera="analytic",
                               form="reference").diagram
    found = default_names(diagram_graphviz(diagram, options={"plant/split": "I/O"}))
    unnamed = sorted(type(s).__name__ for s in diagram.GetSystems()
                     if MEMORY_NAME.match(s.get_name()))
    assert sorted(f.system for f in found if f.kind == "system") == unnamed
    ports = sorted(
        (s.get_name(), port.get_name()) for s in diagram.GetSystems()
        for port in [*(s.get_input_port(i) for i in range(s.num_input_ports())),
                     *(s.get_output_port(i) for i in range(s.num_output_ports()))]
        if DEFAULT_PORT.match(port.get_name()))
    reported = sorted(
        (next(s.get_name() for s in diagram.GetSystems()
              if f.system in (s.get_name(), type(s).__name__)), f.port)
        for f in found if f.kind == "port")
    assert reported == ports


WRITE_UNDER_A_SIZE_LIMIT = """
import resource, signal, sys
sys.path.insert(0, sys.argv[1])
from pydrake.systems.framework import DiagramBuilder
from test_diagram_picture import named_pair
from vservo.analysis.reporting.diagram_picture import render_diagram

builder = DiagramBuilder()
named_pair(builder)
diagram = builder.Build()
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)          # a write past the limit fails
resource.setrlimit(resource.RLIMIT_FSIZE, (256, 256))  # as on a full disk
try:
    render_diagram(diagram, sys.argv[2])
except OSError as e:
    print(e)
"""


def test_a_picture_that_cannot_be_written_is_said_in_plain_words(tmp_path):
    picture = tmp_path / "pair.svg"
    picture.write_text("the earlier picture")
    result = subprocess.run([sys.executable, "-c", WRITE_UNDER_A_SIZE_LIMIT,
                             str(Path(__file__).parent), str(picture)],
                            capture_output=True, text=True, timeout=120)
    said = result.stdout.strip()
    assert said == f"cannot write the diagram picture '{picture}': File too large", \
        result.stdout + result.stderr
    assert "gvwrite" not in result.stdout + result.stderr
    assert picture.read_text() == "the earlier picture", "whole or not at all"


@pytest.mark.slow
def test_the_diagram_command_names_a_picture_it_cannot_write(tmp_path, vservo):
    (tmp_path / "taken.svg").mkdir()
    result = vservo("diagram", "kelly-static", "--camera", "analytic",
                    "--out", tmp_path / "taken.svg")
    assert result.returncode == 1
    assert result.stderr == (f"vservo: error: --out {tmp_path / 'taken.svg'}: is a folder, "
                             f"not a file (the diagram is a picture (svg, png))\n")
