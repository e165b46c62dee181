"""Deprecated: this module is :mod:`vservo.systems.element_block` now (for one release)."""

import warnings

from vservo.systems.element_block import *  # noqa: F403
from vservo.systems.element_block import __all__  # noqa: F401

warnings.warn("vservo.systems.element_system is now vservo.systems.element_block; the old name is "
              "deprecated", DeprecationWarning, stacklevel=2)
