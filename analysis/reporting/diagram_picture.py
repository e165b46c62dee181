"""The diagram as a picture: Drake's Graphviz text, drawn by Graphviz's ``dot``.

:func:`diagram_graphviz` asks Drake for the text (``GetGraphvizString``, with its depth
limit and per-system options such as ``"plant/split": "I/O"``), :func:`render_diagram`
runs ``dot`` on it (the Debian ``graphviz`` package; it is called directly, as the
``graphviz`` Python package would do, since one subprocess call is all it takes), and
:func:`default_names` reads the text back to list the blocks and ports that still carry
Drake's default names, which say nothing in a picture.
"""

import dataclasses as dc
import html
import re
import shutil
import subprocess
from pathlib import Path

from vservo.support.files import atomic_output

__all__ = ["DefaultName", "diagram_graphviz", "render_diagram", "default_names"]

FORMATS = ("svg", "png")
"""What :func:`render_diagram` writes, by file suffix."""

_NODE = re.compile(r"^(s\w+) \[shape=none, (?:border=0, )?label=<(.*?)^>\];$",
                   re.MULTILINE | re.DOTALL)
_CLUSTER = re.compile(r"^subgraph cluster\w+diagram \{.*?label=<(.*?)>;$",
                      re.MULTILINE | re.DOTALL)
_HEADER = re.compile(r"<B>(.*?)</B>(?:<BR/>\s*name=([^\n<]*))?", re.DOTALL)
_PORT = re.compile(r'<TD PORT="([uy])\d+"[^>]*>(.*?)</TD>', re.DOTALL)
_TAG = re.compile(r"<[^>]+>")
_DEFAULT_PORT = re.compile(r"^[uy]\d+$")


@dc.dataclass(frozen=True)
class DefaultName:
    """A block or port whose name is Drake's default."""

    kind: str
    """``"system"`` or ``"port"``."""
    system: str
    """The block: its name, or its class when it has no name of its own."""
    port: str = ""
    """The port's default name (``u0``, ``y0``, ...); empty for a system."""

    def __str__(self) -> str:
        if self.kind == "system":
            return f"unnamed {self.system}"
        return f"port {self.port} of {self.system}"


def diagram_graphviz(diagram, *, max_depth: int | None = None,
                     options: dict[str, str] | None = None) -> str:
    """Drake's Graphviz text of ``diagram``.

    Parameters
    ----------
    diagram : System
        Usually a Diagram.
    max_depth : int, optional
        Depth of nested diagrams to expand (0 draws the diagram as one block).
    options : dict, optional
        ``GetGraphvizString`` options, e.g. ``{"plant/split": "I/O"}`` to draw the plant
        as an input node and an output node (no feedback loops through it).

    """
    return diagram.GetGraphvizString(max_depth=max_depth, options=options or {})


def render_diagram(diagram, path, **graphviz) -> Path:
    """Draw ``diagram`` to ``path`` (``.svg`` or ``.png``) with Graphviz's ``dot``.

    ``graphviz`` keyword arguments go to :func:`diagram_graphviz`. ``dot`` draws to a
    pipe and the picture is written here, whole or not at all (an earlier file is kept),
    so that a file that cannot be written (a full disk, a folder, no permission) is said
    in those words, not as Graphviz's ``gvwrite_no_z problem``. Returns the path.
    """
    path = Path(path)
    fmt = path.suffix.lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"diagram picture must be .svg or .png, got '{path.name}'")
    dot = shutil.which("dot")
    if dot is None:
        raise RuntimeError("Graphviz's `dot` is not installed (`make syslibs` installs it)")
    result = subprocess.run([dot, f"-T{fmt}"], capture_output=True,
                            input=diagram_graphviz(diagram, **graphviz).encode("utf-8"))
    if result.returncode != 0 or not result.stdout:
        said = result.stderr.decode(errors="replace").strip().splitlines() or ["no picture"]
        raise RuntimeError(f"dot could not draw the diagram: {said[0][:200]}")
    try:
        with atomic_output(path) as handle:
            handle.write(result.stdout)
    except OSError as e:
        raise OSError(f"cannot write the diagram picture '{path}': "
                      f"{e.strerror or type(e).__name__}") from None
    return path


def _text(cell: str) -> str:
    return html.unescape(_TAG.sub("", cell)).strip()


def _system_names(label: str) -> tuple[str, str | None]:
    """(class, name or None) of a block's Graphviz label."""
    header = _HEADER.search(label)
    if header is None:
        return "", None
    name = header.group(2)
    return _text(header.group(1)), None if name is None else html.unescape(name.strip())


def default_names(graphviz: str) -> list[DefaultName]:
    """Blocks and ports of a Graphviz text of Drake that carry default names.

    A block has a default name when it was never named: a DiagramBuilder then names it
    after its address (``drake/systems/ZeroOrderHold@0000557f...``), which Drake leaves
    out of the picture, showing the class alone. A port has one when it is called
    ``u<k>`` or ``y<k>``, the names Drake gives ports declared without a name.
    Greyed-out ports (zero-sized) count like the others.
    """
    found = [DefaultName("system", system_class)
             for system_class, name in map(_system_names, _CLUSTER.findall(graphviz))
             if not name]
    for _node, label in _NODE.findall(graphviz):
        system_class, name = _system_names(label)
        if not system_class:
            continue
        if not name:
            found.append(DefaultName("system", system_class))
        who = name or system_class
        found += [DefaultName("port", who, _text(cell)) for _side, cell in _PORT.findall(label)
                  if _DEFAULT_PORT.match(_text(cell))]
    return found
