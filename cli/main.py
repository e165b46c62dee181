"""Entry point of the ``vservo`` command: parses arguments and dispatches to a command.

Bad input ends with one line on stderr, ``vservo: error: ...``, and a non-zero exit;
a warning is one line, ``vservo: warning: ...``; an interrupted command says so and
exits with 130. A command's module (and Drake, OpenCV, Dask ...) is imported only when
that command runs, so ``vservo --help`` and ``vservo scenarios`` start at once; Ctrl-C
during those imports is handled too.
"""

import argparse
import os
import signal
import sys
import warnings

__all__ = ["main", "entry", "build_parser", "error_line", "COMMANDS", "CLUSTER_COMMANDS",
           "MAX_ERROR_LENGTH"]

COMMANDS = {
    "scenarios": ("scenario_cmds", "list the built-in scenarios"),
    "show": ("scenario_cmds", "print a fully resolved scenario (--explain: what each key "
                              "means)"),
    "model": ("model_cmd", "print a robot model's parameters (and, with --q, its kinematics "
                           "and dynamics at a configuration)"),
    "features": ("features_cmd", "find the dark discs in an image file"),
    "snapshot": ("snapshot_cmd", "render the scenario's camera view and mark what is seen"),
    "run": ("run_cmd", "simulate a scenario; write log.npz, figures, a replay, a video"),
    "calibrate": ("calibrate_cmd", "calibrate a camera (CH eq. 9-12)"),
    "analyze": ("analyze_cmd", "linearise the continuous loop and lift the multirate one; "
                               "check the papers' stability claims"),
    "diagram": ("diagram_cmd", "draw a scenario's block diagram (SVG or PNG)"),
    "sweep": ("sweep_cmd", "run a scenario over a grid and Monte-Carlo draws on Dask"),
    "sweep-plot": ("sweep_cmd", "heat map of a sweep's metric over two parameters"),
    "budget": ("budget_cmd", "error budget of CH's open-loop positioning, cause by cause"),
    "basin": ("basin_cmd", "the basin of attraction over initial conditions, simulated, "
                           "with its proved and sampled estimates"),
}
"""Each command: the module of ``vservo.cli`` that registers it, and its one-line help."""

CLUSTER_COMMANDS = ("sweep", "budget", "basin")
"""The commands that run a local Dask cluster unless given ``--scheduler``: the server its
workers are forked from starts before their modules are imported
(:func:`~vservo.analysis.batch.processes.start_worker_server`)."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are a single line."""

    def error(self, message):
        """Print ``vservo: error: message`` and exit with status 2."""
        self.exit(2, f"vservo: error: {message}\n")


def build_parser(command: str | None = None, *, lazy: bool = False
                 ) -> argparse.ArgumentParser:
    """The parser of ``vservo``: every command in full, or, ``lazy``, only ``command``.

    Lazily, the other commands (all of them, when ``command`` is None) are listed with
    their help only, so that their modules need not be imported.
    """
    import importlib.metadata  # here, not at the top: under main's Ctrl-C handling

    parser = _Parser(prog="vservo", description="Drake models of two fixed-camera "
                     "visual-servo schemes: Castano & Hutchinson, and Kelly et al.")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {importlib.metadata.version('vservo')}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    if not lazy:
        wanted = {module for module, _ in COMMANDS.values()}
    else:
        wanted = {COMMANDS[command][0]} if command in COMMANDS else set()
    registered = set()
    for name, (module, text) in COMMANDS.items():
        if module in wanted:
            if module not in registered:
                importlib.import_module(f"vservo.cli.{module}").register(sub)
                registered.add(module)
        else:
            sub.add_parser(name, help=text, add_help=False)
    return parser


def _command(argv) -> str | None:
    """The command named in ``argv`` (its first word that is not an option), if any."""
    return next((word for word in argv if not word.startswith("-")), None)


def _runs_local_workers(argv) -> bool:
    """Whether ``argv`` runs a command of :data:`CLUSTER_COMMANDS` on a local cluster."""
    return (_command(argv) in CLUSTER_COMMANDS and not any(
        word in ("-h", "--help") or word.split("=")[0] == "--scheduler" for word in argv))


class _Stop:
    """SIGINT (Ctrl-C) or SIGTERM as Python's KeyboardInterrupt, remembering which came.

    A batch system stops a job with SIGTERM: the command stops as at a Ctrl-C, keeping
    what it has (a run's partial log). A Ctrl-C that arrives inside a compiled module (an
    import, a pybind11 call converting its arguments) can reach the command as that
    module's own error, its KeyboardInterrupt lost; the command was still interrupted.
    """

    def __init__(self):
        self.signum = None

    def __call__(self, signum, frame):
        self.signum = signum
        raise KeyboardInterrupt


_UNSET = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}
"""Each stop signal's handler when no one has set it: only then does vservo handle it (a
background job's ignored SIGINT, or a caller's own handler, is left as it is)."""


def main(argv=None) -> int:
    """Run ``vservo`` with ``argv`` (default: the process arguments); return the exit code."""
    return _run(argv)[0]


def _run(argv) -> tuple[int, bool]:
    """The exit code, and whether a stop signal reached the command through Python's handling.

    Stopped by a signal, the command exits with 128 + the signal (130 Ctrl-C, 143 SIGTERM).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
    stop = _Stop()
    handled = [signum for signum, unset in _UNSET.items() if signal.getsignal(signum) is unset]
    for signum in handled:
        signal.signal(signum, stop)
    interrupted = False
    try:
        if _runs_local_workers(argv):
            from vservo.analysis.batch.processes import start_worker_server

            start_worker_server()
        with warnings.catch_warnings():
            warnings.showwarning = _warning_line
            args = build_parser(_command(argv), lazy=True).parse_args(argv)
            code = args.func(args) or 0
    except KeyboardInterrupt:
        interrupted = True
    except Exception as e:
        if stop.signum is None:   # else a compiled call made the signal its own error
            if not isinstance(e, ValueError | OSError | RuntimeError):
                raise
            print(f"vservo: error: {error_line(e)}", file=sys.stderr)
            return 1, False
    finally:
        for signum in handled:
            if signal.getsignal(signum) is stop:
                signal.signal(signum, _UNSET[signum])
    if interrupted or stop.signum is not None:   # a signal: also when a library swallowed it
        print("vservo: interrupted", file=sys.stderr)
        return 128 + (stop.signum or signal.SIGINT), True
    return code, False


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:
    """Show a warning as one line, ``vservo: warning: ...`` (warnings.showwarning)."""
    print(f"vservo: warning: {error_line(message)}", file=file or sys.stderr)


MAX_ERROR_LENGTH = 500
"""The longest error line (characters): a message that quoted a whole value is cut."""


def error_line(error: Exception) -> str:
    """``error`` as one line of at most MAX_ERROR_LENGTH characters, its middle cut."""
    message = " ".join(str(error).split()) or type(error).__name__
    if len(message) <= MAX_ERROR_LENGTH:
        return message
    cut = " [...] "
    head = (MAX_ERROR_LENGTH - len(cut)) * 4 // 5
    return message[:head] + cut + message[len(message) - (MAX_ERROR_LENGTH - len(cut) - head):]


def entry() -> None:
    """The ``vservo`` command: :func:`main`, then exit with its code.

    After a Ctrl-C (or SIGTERM) that reached the command as a KeyboardInterrupt the
    process ends at once, its output flushed: what the command wrote is complete (every
    file is closed by then), and a simulation stopped inside a compiled call can leave
    Drake objects that crash Python's own shutdown. A command that handles the signal
    itself (a sweep: it writes its rows and closes its cluster) exits normally.
    """
    code, abrupt = _run(None)
    if abrupt:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
