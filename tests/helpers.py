"""Helpers shared by the tests: the checkout's root, and what the tests that start real
processes need."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent  # the checkout


def read_until(proc: subprocess.Popen, prefix: str, timeout: float = 120.0) -> str:
    """The first line of ``proc``'s stdout that starts with ``prefix``.

    Fails with everything the process printed if it ends first; a process that prints
    nothing of the kind within ``timeout`` s is killed, which fails the same way.
    """
    watchdog = threading.Timer(timeout, proc.kill)
    watchdog.start()
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if line.startswith(prefix):
                return line
    finally:
        watchdog.cancel()
    raise AssertionError("".join(lines) + (proc.stderr.read() if proc.stderr else ""))


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def cli_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "smcsim.cli", *args]


def descendants(pid: int) -> set[int]:
    """``pid`` and every process below it."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents[int(entry.name)] = int(fields[1])
    out, frontier = {pid}, [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parents.items() if pp == p and c not in out]
        out.update(kids)
        frontier += kids
    return out


def listening_addresses(pids: set[int]) -> list[tuple[str, int]]:
    """``(address, port)`` of every TCP socket in LISTEN state owned by ``pids``."""
    inodes = set()
    for pid in pids:
        try:
            fds = list(Path(f"/proc/{pid}/fd").iterdir())
        except OSError:  # the process has ended
            continue
        for fd in fds:
            try:
                link = os.readlink(fd)
            except OSError:  # a descriptor closed since the listing (a busy process)
                continue
            if link.startswith("socket:["):
                inodes.add(link[8:-1])
    out = []
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] != "0A" or cols[9] not in inodes:  # 0A: LISTEN
                continue
            hex_addr, hex_port = cols[1].split(":")
            raw = bytes.fromhex(hex_addr)
            if width == 8:
                addr = socket.inet_ntop(socket.AF_INET, raw[::-1])
            else:
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                addr = socket.inet_ntop(socket.AF_INET6, words)
            out.append((addr, int(hex_port, 16)))
    return out


def kill_after(argv: list[str], checkpoint: Path, iterations: int, timeout: float = 300) -> int:
    """Start a tuning command, SIGKILL it once its checkpoint logs ``iterations`` iterations
    (or it ends, or ``timeout`` s pass); the iterations logged."""
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if checkpoint.exists():
            with np.load(checkpoint) as data:
                if int(data["count"]) >= iterations:
                    break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    with np.load(checkpoint) as data:
        return int(data["count"])
