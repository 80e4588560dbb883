"""Serving a live viewer: on loopback only, on free ports, ending with the run; a taken
port or an unknown address is a one-line error."""

from __future__ import annotations

import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest
from helpers import cli_argv, descendants, free_port, listening_addresses, read_until

from smcsim import cli


@pytest.fixture
def served(tmp_path):
    """``smcsim run vdp-track --serve --rrd`` on free ports, running until the test ends."""
    grpc, web = free_port(), free_port()
    rrd = tmp_path / "served.rrd"
    argv = cli_argv(
        "run",
        "vdp-track",
        "--set",
        "duration=2",
        "--serve",
        "--rrd",
        str(rrd),
        "--port",
        str(grpc),
        "--web-port",
        str(web),
    )
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = read_until(proc, "serving")
    yield proc, grpc, web, rrd, line
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def test_serve_listens_on_loopback_only(served):
    proc, grpc, web, _, line = served
    assert f"http://127.0.0.1:{web}/" in line
    sockets = listening_addresses(descendants(proc.pid))
    assert {port for _, port in sockets} >= {grpc, web}
    wildcard = [(a, p) for a, p in sockets if a in ("0.0.0.0", "::")]
    assert not wildcard, f"listening on every interface: {wildcard}"
    assert all(a in ("127.0.0.1", "::1") for a, _ in sockets), sockets


def test_serve_child_ends_with_the_run(served):
    proc, grpc, _, _, _ = served
    family = descendants(proc.pid)
    assert len(family) >= 2  # the rerun child
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 130  # Ctrl-C ends a served run as it ends any command
    assert "smcsim: interrupted" in proc.stderr.read()
    time.sleep(0.5)
    alive = [p for p in family if Path(f"/proc/{p}").exists()]
    assert not alive
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", grpc))  # the port is free again


def test_serve_and_rrd_together_write_the_whole_trace(served):
    from rerun.chunk import RrdReader

    _, _, _, rrd, _ = served
    nt = round(2 / 0.01)
    times = set()
    for chunk in RrdReader(str(rrd)).stream().to_chunks():
        if chunk.entity_path == "/states/pid-smc/output":
            rb = chunk.to_record_batch()
            if "sim_time" in rb.schema.names:
                times.update(rb.column("sim_time").to_pylist())
    assert len(times) == nt


def test_a_second_serve_on_a_taken_port_is_a_one_line_error(served, capsys):
    _, grpc, _, _, _ = served
    code = cli.main(
        [
            "run",
            "vdp-track",
            "--set",
            "duration=1",
            "--serve",
            "--port",
            str(grpc),
            "--web-port",
            str(free_port()),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert f"port {grpc}" in err and "in use" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_bind_to_an_unknown_address_is_a_one_line_error(capsys):
    code = cli.main(
        ["run", "vdp-track", "--set", "duration=1", "--serve", "--bind", "no.such.host.invalid"]
    )
    err = capsys.readouterr().err
    assert code == 2 and "--bind" in err and len(err.strip().splitlines()) == 1
