"""``arcsnake sim`` as a user runs it: prints its URLs, serves, stops cleanly on SIGTERM and on Ctrl-C."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import httpx
import pytest


def start(*args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("ARCSNAKE_TOKEN", None)
    return subprocess.Popen(
        [sys.executable, "-m", "app.cli", "sim", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )


def read_api_url(proc: subprocess.Popen[str], timeout_s: float = 60.0) -> tuple[str, list[str]]:
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(r"API:\s+(http://\S+)/api/v1", line)
        if m:
            return m.group(1), lines
    raise AssertionError("no API URL printed:\n" + "".join(lines))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sim_prints_its_urls_serves_and_stops_cleanly(sig: signal.Signals) -> None:
    proc = start("--port", "0", "--view-port", "0", "--segments", "5", "--terrain", "gravel")
    try:
        url, lines = read_api_url(proc)
        robot = httpx.get(url + "/api/v1/robot", timeout=10).json()
        assert robot["segments"] == 5 and robot["backend"] == "sim"
        state = httpx.get(url + "/api/v1/state", timeout=10).json()
        assert state["terrain"] == "gravel"
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, "".join(lines) + out
    assert "stopped." in out and "Traceback" not in out


def test_sim_refuses_to_listen_beyond_loopback_without_a_secret() -> None:
    proc = start("--host", "0.0.0.0", "--port", "0", "--no-view")
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "operator secret" in out and "--token" in out
