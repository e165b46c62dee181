"""Stability analysis, maps and reports; builds every diagram through vservo.diagrams."""
