"""The command line's Rerun recording: its options and its lifecycle.

The recording is opened before any simulation (so a bad path or a taken port is an
error before work starts), and the ``.rrd`` file is whole or absent.
"""

from __future__ import annotations

import argparse
import sys
import time

from smcsim import scenarios as sc
from smcsim.network import DEFAULT_BIND, DEFAULT_GRPC_PORT, DEFAULT_VIEWER, DEFAULT_WEB_PORT

__all__ = ["Trace", "add_trace_options"]


class Trace:
    """The Rerun recording of a command, opened before any simulation (errors come first).

    Used as ``with Trace(args, family.view) as trace:`` (the plant family's
    :class:`~smcsim.scenarios.View`, which lays out the viewer), it closes on success and
    drops a partial recording on any exception. The ``.rrd`` file is whole or absent: it
    replaces its target only in :meth:`close`.
    """

    def __init__(self, args: argparse.Namespace, view: sc.View) -> None:
        self.recording = None
        self.args = args
        if not (args.rrd or args.serve or args.connect):
            return
        from smcsim import viz  # rerun is imported only when a trace is asked for

        self.viz = viz
        self.recording = viz.open_recording(
            rrd=args.rrd,
            serve=args.serve,
            connect=args.connect,
            bind=args.bind,
            grpc_port=args.port,
            web_port=args.web_port,
        )
        if args.serve and args.bind not in ("127.0.0.1", "::1", "localhost"):
            print(
                f"warning: serving on {args.bind}: anyone who can reach this address can "
                "read the recording",
                file=sys.stderr,
            )
        self.recording.stream.send_blueprint(viz.blueprint(view.scene, view.title))
        self.count = 0

    def __enter__(self) -> Trace:
        return self

    def __exit__(self, kind, error, traceback) -> None:
        """Drop the partial recording on any exception (Ctrl-C included), else close it."""
        if kind is None:
            self.close()
        else:
            self.abort()

    def log(self, setup: sc.Setup, result, label: str) -> None:
        if self.recording is None:
            return
        model = getattr(setup.plant, "model", None)
        self.viz.log_run(
            self.recording.stream, result, label=label, model=model, color_index=self.count
        )
        self.count += 1

    def abort(self) -> None:
        """Drop a partial recording (an error or Ctrl-C before :meth:`close`)."""
        if self.recording is not None:
            self.recording.close(ok=False)
            self.recording.stop_viewer()
            self.recording = None

    def close(self) -> None:
        recording = self.recording
        if recording is None:
            return
        recording.close(ok=True)
        if self.args.rrd:
            print(f"wrote {self.args.rrd} (open it with: rerun {self.args.rrd})")
        if self.args.connect:
            print(f"streamed to the viewer at {self.args.connect}")
        try:
            if recording.url:  # served until Ctrl-C, reported as the interrupt (status 130)
                print(
                    f"serving the Rerun web viewer at {recording.url} (Ctrl-C to stop)", flush=True
                )
                while recording.viewer is not None and recording.viewer.proc.poll() is None:
                    time.sleep(0.5)
        finally:
            recording.stop_viewer()
            self.recording = None


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 < port < 65536:
        raise argparse.ArgumentTypeError(f"a port must lie in [1, 65535], got {port}")
    return port


def add_trace_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rrd", metavar="PATH", help="save the Rerun trace to this .rrd file (atomically)"
    )
    p.add_argument(
        "--serve",
        action="store_true",
        help="serve a Rerun web viewer (on loopback unless --bind) and print its address",
    )
    p.add_argument(
        "--bind",
        default=DEFAULT_BIND,
        metavar="ADDR",
        help=f"address --serve listens on (default {DEFAULT_BIND}; another address exposes "
        "the recording to whoever can reach it)",
    )
    p.add_argument(
        "--port",
        type=_port,
        default=DEFAULT_GRPC_PORT,
        help=f"gRPC port of --serve (default {DEFAULT_GRPC_PORT})",
    )
    p.add_argument(
        "--web-port",
        type=_port,
        default=DEFAULT_WEB_PORT,
        help=f"web viewer port of --serve (default {DEFAULT_WEB_PORT})",
    )
    p.add_argument(
        "--connect",
        nargs="?",
        const=DEFAULT_VIEWER,
        default=None,
        metavar="ADDR",
        help=f"stream to a running Rerun viewer (default address {DEFAULT_VIEWER})",
    )
