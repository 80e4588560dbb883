"""Suite-wide fixtures."""

from __future__ import annotations

import signal
import socket
from collections.abc import Iterator

import pytest

from smcsim.network import DEFAULT_BIND, DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT

# A suite started in the background of a non-interactive shell inherits SIGINT ignored,
# and so would every process it starts: the tests that send Ctrl-C to a command would
# find it ignored. The suite's processes start with Python's own handling of SIGINT.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session", autouse=True)
def default_ports_taken() -> Iterator[list[int]]:
    """The viewer's default ports are held for the whole session, as another program on a
    shared machine may hold them: every test must take free ports of its own."""
    held, socks = [], []
    for port in (DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT):
        sock = socket.socket()
        try:
            sock.bind((DEFAULT_BIND, port))
            sock.listen()
        except OSError:  # held already, by something else
            sock.close()
            continue
        socks.append(sock)
        held.append(port)
    yield held
    for sock in socks:
        sock.close()
