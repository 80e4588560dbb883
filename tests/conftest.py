"""Suite-wide fixtures."""

from __future__ import annotations

import socket
from collections.abc import Iterator

import pytest

from smcsim.network import DEFAULT_BIND, DEFAULT_GRPC_PORT, DEFAULT_WEB_PORT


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
