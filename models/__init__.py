"""Data of vservo: robot descriptions, parameter sets, camera presets, scenarios.

Only file locations live here; everything else in this folder is data.
"""

from pathlib import Path

__all__ = ["MODELS_DIR", "PACKAGE_XML", "PACKAGE_NAME"]

MODELS_DIR = Path(__file__).resolve().parent
"""The folder holding this package's data files."""

PACKAGE_XML = MODELS_DIR / "package.xml"
"""The ``package.xml`` that makes ``package://vservo_models/...`` URIs resolve."""

PACKAGE_NAME = "vservo_models"
"""The package name used in ``package://`` URIs."""
