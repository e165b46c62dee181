"""An X display to render on: the user's, or a private Xvfb started for this process.

Drake's RenderEngineGl draws off-screen but through GLX, so it needs an X server.
:func:`x_display` answers once per process: the display named by ``DISPLAY`` if it can
be opened, otherwise -- when ``DISPLAY`` is not set and ``Xvfb`` is on the PATH -- a
private Xvfb. The private server

* picks a free display number itself (``-displayfd``: the X server takes the number's
  lock atomically), so processes starting servers at the same time never collide;
* is exported as ``DISPLAY`` (Drake reads it there), so child processes started later,
  e.g. spawned Dask workers, render on it too;
* runs with ``-terminate`` and this process keeps a connection to it open for its whole
  life: when the last client is gone -- this process and its children, however they
  end -- the server exits by itself. It is never killed from here, because Xlib ends a
  process whose display goes away under an open GL context with exit status 1;
* runs in its own session, so a Ctrl-C meant for this process does not reach it.

The connection is opened with libX11 through ctypes: it is one call, and libX11 is
already there (Drake links against it); no Python X binding is needed for it.
"""

import ctypes
import ctypes.util
import dataclasses as dc
import os
import select
import shutil
import subprocess
import tempfile
import threading

__all__ = ["XDisplay", "x_display", "XVFB_START_TIMEOUT"]

XVFB_START_TIMEOUT = 30.0
"""Seconds to wait for a private Xvfb to report its display number."""


@dc.dataclass(frozen=True)
class XDisplay:
    """The X display this process renders on, or why there is none."""

    name: str | None
    """Display name (``:1``), None when there is no usable display."""
    private: bool = False
    """The display is an Xvfb started by this process."""
    problem: str = ""
    """Why there is no usable display (empty when there is one)."""
    pid: int | None = None
    """The process id of the private Xvfb (None for the user's display)."""

    def __str__(self) -> str:
        if self.name is None:
            return f"no X display: {self.problem}"
        return f"private Xvfb on {self.name}" if self.private else f"X display {self.name}"


_lock = threading.Lock()
_display: XDisplay | None = None
_keep: list = []  # the open connection (and the Popen) of a private Xvfb, for the process's life


def x_display() -> XDisplay:
    """The X display this process can render on, starting a private Xvfb if needed.

    Decided at the first call and remembered for the process (thread-safe).

    Returns
    -------
    XDisplay
        The display, or ``name=None`` and the ``problem``: ``DISPLAY`` names a display
        that cannot be opened, or it is not set and Xvfb is not installed or failed.

    """
    global _display
    with _lock:
        if _display is None:
            _display = _find_display()
        return _display


def _find_display() -> XDisplay:
    libx11 = _libx11()
    if libx11 is None:
        return XDisplay(None, problem="libX11 is not installed")
    name = os.environ.get("DISPLAY", "")
    if name:
        connection = libx11.XOpenDisplay(name.encode())
        if not connection:
            return XDisplay(None, problem=f"DISPLAY={name} cannot be opened")
        libx11.XCloseDisplay(connection)
        return XDisplay(name)
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        return XDisplay(None, problem="DISPLAY is not set and Xvfb is not installed "
                                      "(Debian package xvfb)")
    return _start_xvfb(xvfb, libx11)


def _libx11():
    path = ctypes.util.find_library("X11")
    if path is None:
        return None
    libx11 = ctypes.CDLL(path)
    libx11.XOpenDisplay.restype = ctypes.c_void_p
    libx11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    libx11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    return libx11


def _start_xvfb(xvfb: str, libx11) -> XDisplay:
    """Start Xvfb on a display number of its choosing; connect to it and export it."""
    read_fd, write_fd = os.pipe()
    log = tempfile.TemporaryFile()
    try:
        process = subprocess.Popen(
            [xvfb, "-displayfd", str(write_fd), "-screen", "0", "64x64x24",
             "-nolisten", "tcp", "-terminate"],
            pass_fds=(write_fd,), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=log, start_new_session=True)
    finally:
        os.close(write_fd)
    number = _read_number(read_fd)
    os.close(read_fd)
    name = f":{number}" if number else ""
    connection = libx11.XOpenDisplay(name.encode()) if name else None
    if not connection:
        process.kill()
        process.wait()
        log.seek(0)
        lines = log.read().decode(errors="replace").strip().splitlines()
        return XDisplay(None, problem="Xvfb did not start"
                                      + (f": {lines[-1]}" if lines else ""))
    log.close()
    _keep.extend([process, connection])
    os.environ["DISPLAY"] = name
    return XDisplay(name, private=True, pid=process.pid)


def _read_number(fd: int) -> str:
    """The display number Xvfb writes to ``fd`` once it accepts connections ("" if none)."""
    text = b""
    while not text.endswith(b"\n"):
        ready, _, _ = select.select([fd], [], [], XVFB_START_TIMEOUT)
        chunk = os.read(fd, 16) if ready else b""
        if not chunk:
            return ""
        text += chunk
    return text.decode().strip()
