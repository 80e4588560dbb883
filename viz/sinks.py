"""Where a recording goes: an ``.rrd`` file, a web viewer served from this machine, or a
running viewer. Nothing here ever spawns a native viewer window.

- ``rrd``: Rerun's file sink writes a temporary file beside the target; :meth:`Recording.close`
  renames it over the target only after a complete run (``ok=True``), so an error or
  Ctrl-C leaves the previous recording, or none, never a partial one.
- ``serve``: the ``rerun`` executable shipped with rerun-sdk is started as a child process
  (``rerun --serve-web --bind ADDR``), listening on loopback unless another ``bind`` is
  given, and the recording streams to it over gRPC. The child ends with the recording
  (and with this process, even if it is killed). A taken port is a one-line error naming it.
- ``connect``: stream to a viewer already running at a gRPC address.

Several sinks may be combined (``rrd`` with ``serve``: the file holds the whole trace).
"""

from __future__ import annotations

import contextlib
import errno
import functools
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import quote, urlparse

import rerun as rr

from smcsim.io import AtomicFile
from smcsim.network import DEFAULT_BIND, DEFAULT_GRPC_PORT, DEFAULT_VIEWER, DEFAULT_WEB_PORT
from smcsim.processes import die_with_parent

__all__ = [
    "DEFAULT_BIND",
    "DEFAULT_GRPC_PORT",
    "DEFAULT_VIEWER",
    "DEFAULT_WEB_PORT",
    "Recording",
    "open_recording",
]

START_TIMEOUT_S = 30.0


def rerun_executable() -> Path:
    """The ``rerun`` binary of the installed rerun-sdk."""
    import rerun_cli

    exe = Path(rerun_cli.__file__).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if not exe.is_file():
        raise OSError(f"the rerun executable is missing from rerun-sdk ({exe})")
    return exe


def _port_free(bind: str, port: int) -> bool:
    """Whether ``port`` on ``bind`` can be listened on; ``ValueError`` where ``bind`` is
    not an address of this machine (that is not a port in use)."""
    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((bind, port))
        except OSError as err:
            if err.errno == errno.EADDRNOTAVAIL:
                raise ValueError(
                    f"--bind {bind}: not an address of this machine (give one of its own "
                    "interfaces, 127.0.0.1 for this machine only, or 0.0.0.0 for all)"
                ) from None
            return False
    return True


def _connect_host(bind: str) -> str:
    """The address this machine reaches a server bound to ``bind`` at."""
    if bind in ("0.0.0.0", ""):
        return "127.0.0.1"
    if bind == "::":
        return "::1"
    return bind


class WebViewer:
    """A ``rerun --serve-web`` child process bound to ``bind``."""

    def __init__(self, bind: str, grpc_port: int, web_port: int) -> None:
        for port, what in ((grpc_port, "gRPC"), (web_port, "web viewer")):
            if not 0 < port < 65536:
                raise ValueError(f"the {what} port must lie in [1, 65535], got {port}")
        if grpc_port == web_port:
            raise ValueError(f"the gRPC and web viewer ports must differ, both are {grpc_port}")
        try:
            socket.getaddrinfo(bind, None, proto=socket.IPPROTO_TCP)
        except socket.gaierror:
            raise ValueError(f"--bind {bind!r} is not an address of this machine") from None
        for port, flag in ((grpc_port, "--port"), (web_port, "--web-port")):
            if not _port_free(bind, port):
                raise OSError(
                    f"port {port} on {bind} is in use (another viewer?); stop it or choose "
                    f"another with {flag}"
                )
        self.bind, self.grpc_port, self.web_port = bind, grpc_port, web_port
        host = _connect_host(bind)
        shown = f"[{host}]" if ":" in host else host
        self.grpc_url = f"rerun+http://{shown}:{grpc_port}/proxy"
        self.url = f"http://{shown}:{web_port}/?url={quote(self.grpc_url, safe='')}"
        cmd = [
            str(rerun_executable()),
            "--serve-web",
            "--bind",
            bind,
            "--port",
            str(grpc_port),
            "--web-viewer-port",
            str(web_port),
        ]
        env = {**os.environ, "RERUN_ANALYTICS": "false"}
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            env=env,
            preexec_fn=(
                functools.partial(die_with_parent, os.getpid())
                if sys.platform.startswith("linux")
                else None  # no preexec_fn on Windows
            ),
        )
        self._wait_listening(host)

    def _wait_listening(self, host: str) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                err = (self.proc.stderr.read() or b"").decode(errors="replace").strip()
                last = err.splitlines()[-1] if err else f"exit status {self.proc.returncode}"
                raise OSError(f"the Rerun web viewer did not start: {last}")
            ready = 0
            for port in (self.grpc_port, self.web_port):
                with contextlib.suppress(OSError), socket.create_connection((host, port), 0.2):
                    ready += 1
            if ready == 2:
                return
            time.sleep(0.05)
        self.stop()
        raise OSError(f"the Rerun web viewer did not start within {START_TIMEOUT_S:.0f} s")

    @property
    def pid(self) -> int:
        return self.proc.pid

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stderr is not None:
            self.proc.stderr.close()


def _check_viewer(address: str) -> None:
    parsed = urlparse(address.replace("rerun+", "", 1))
    host, port = parsed.hostname or "127.0.0.1", parsed.port or DEFAULT_GRPC_PORT
    try:
        with socket.create_connection((host, port), timeout=1.0):
            pass
    except OSError:
        raise ValueError(
            f"no Rerun viewer listening at {address}; start one with `rerun` or use --rrd"
        ) from None


class Recording:
    """A recording stream and its sinks; :meth:`close` finishes them.

    ``stream`` is the :class:`rerun.RecordingStream` to log to, ``url`` the web viewer's
    address when serving (else ``None``), ``viewer`` the served child process. Used as a
    context manager it closes with ``ok`` set by whether the block raised.
    """

    def __init__(
        self,
        *,
        rrd: str | os.PathLike | None = None,
        serve: bool = False,
        connect: str | None = None,
        bind: str = DEFAULT_BIND,
        grpc_port: int = DEFAULT_GRPC_PORT,
        web_port: int = DEFAULT_WEB_PORT,
        application_id: str = "smcsim",
    ) -> None:
        self.rrd = Path(rrd) if rrd is not None else None
        self.file: AtomicFile | None = None
        self.viewer: WebViewer | None = None
        self.url: str | None = None
        if connect is not None:
            _check_viewer(connect)
        if self.rrd is not None:
            self.file = AtomicFile(self.rrd, "--rrd")
        try:
            if serve:
                self.viewer = WebViewer(bind, grpc_port, web_port)
                self.url = self.viewer.url
            self.stream = rr.RecordingStream(application_id)
            sinks: list = []
            if self.file is not None:
                sinks.append(rr.FileSink(str(self.file.tmp)))
            if connect is not None:
                sinks.append(rr.GrpcSink(connect))
            if self.viewer is not None:
                sinks.append(rr.GrpcSink(self.viewer.grpc_url))
            if sinks:
                self.stream.set_sinks(*sinks)
        except BaseException:
            self._release(ok=False)
            raise

    def close(self, ok: bool = True) -> None:
        """Flush and detach the sinks; on ``ok`` the ``.rrd`` file replaces its target,
        otherwise it is removed. A served viewer keeps running until :meth:`stop_viewer`."""
        self.stream.flush()
        self.stream.disconnect()
        if self.file is not None:
            if ok:
                self.file.commit()
            else:
                self.file.discard()
            self.file = None

    def stop_viewer(self) -> None:
        if self.viewer is not None:
            self.viewer.stop()
            self.viewer = None

    def _release(self, ok: bool) -> None:
        if self.file is not None and not ok:
            self.file.discard()
            self.file = None
        self.stop_viewer()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.close(ok=exc_type is None)
        finally:
            self.stop_viewer()


def open_recording(**sinks: object) -> Recording:
    """A new :class:`Recording` with the requested sinks (keyword arguments of
    :class:`Recording`; see the module docstring). With no sink the stream buffers in memory.
    """
    return Recording(**sinks)  # type: ignore[arg-type]
