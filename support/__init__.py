"""Process plumbing every layer may use: an X display to render on, files written whole.

Not a layer of the loop: nothing here knows of robots, cameras or scenarios.

The modules (import them by name, e.g. ``from vservo.support.files import ...``).
"""

__all__ = [
    "display",
    "files",
]
