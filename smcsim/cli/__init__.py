"""The smcsim command line: ``smcsim list | run | compare | tune | robust | figures``.

Errors are one line on stderr and exit status 2, never a traceback; every output path is
checked before any simulation starts. Traces go to Rerun only when asked (``--rrd``,
``--serve``, ``--connect``); nothing ever spawns a viewer window.

One module a command family (:mod:`.run`: list, run, compare, figures; :mod:`.tune`;
:mod:`.robust`), what they share in :mod:`.common` and the Rerun recording in
:mod:`.trace`; no command module imports another.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from smcsim import __version__
from smcsim import scenarios as sc
from smcsim.cli import benchmark, robust, tune
from smcsim.cli import run as commands
from smcsim.cli.common import add_set_option
from smcsim.cli.trace import add_trace_options
from smcsim.control.controllers import CONTROLLERS
from smcsim.interrupt import Interrupt, check_interrupt, from_interrupt
from smcsim.io import discard_pending

__all__ = ["build_parser", "main"]

DESCRIPTION = (
    "smcsim: PID-type sliding mode control on MuJoCo and analytic plants. "
    "Commands: list, run, compare, tune, robust, benchmark, figures."
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smcsim", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"smcsim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list scenarios and controllers")
    p.add_argument("--params", metavar="SCENARIO", help="also list a scenario's parameters")
    p.set_defaults(func=commands.cmd_list)
    for name, func, helptext in (
        ("run", commands.cmd_run, "simulate one scenario with one controller"),
        ("compare", commands.cmd_compare, "all controllers (or balance laws) on one scenario"),
    ):
        p = sub.add_parser(name, help=helptext, description=helptext)
        p.add_argument("scenario", help=f"one of: {', '.join(sc.SCENARIOS)}")
        if name == "run":
            p.add_argument(
                "--controller",
                default=None,
                help="controller name (default: the scenario's own); one of: "
                f"{', '.join((*CONTROLLERS, 'swingup'))}",
            )
        add_set_option(p)
        p.add_argument("--json", metavar="PATH", help="write the results as JSON (atomically)")
        p.add_argument(
            "--gains",
            metavar="PATH",
            help="run with the best_gains of a 'smcsim tune --json' file (before --set)",
        )
        add_trace_options(p)
        p.set_defaults(func=func)
    tune.add_tune_parser(sub)
    robust.add_robust_parser(sub)
    benchmark.add_benchmark_parser(sub)
    p = sub.add_parser("figures", help="regenerate the paper's result figures as PNG")
    p.add_argument("--out", default=".", metavar="DIR", help="folder to write into (default .)")
    p.add_argument(
        "--only", type=int, nargs="+", metavar="N", help="only these figures (3-7, 9, 10, 11)"
    )
    p.set_defaults(func=commands.cmd_figures)
    return parser


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # the same clean-up as Ctrl-C: partial files are removed


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command as given
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        check_interrupt()  # one that an import swallowed while the parser was built
        return int(args.func(args))
    except BrokenPipeError:  # the reader went away (smcsim list | head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports it
    except (ValueError, OSError) as err:
        if Interrupt.seen or from_interrupt(err):  # a Ctrl-C turned into another error
            print("smcsim: interrupted", file=sys.stderr)
            return 130
        print(f"smcsim: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("smcsim: interrupted", file=sys.stderr)
        return 130
    finally:
        discard_pending()  # an interrupted write's temporary file, wherever it stopped
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
