"""Diagram factories, typed scenarios and their loading, the simulate-and-log runner."""
