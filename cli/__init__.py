"""The ``vservo`` command line: one module per command, wired in :mod:`vservo.cli.main`."""
