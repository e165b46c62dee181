"""Helpers for code that runs in double and in AutoDiffXd alike."""

__all__ = ["to_float"]


def to_float(x) -> float:
    """The value of a float or of an AutoDiffXd (its derivatives dropped)."""
    return float(x.value()) if hasattr(x, "value") else float(x)
