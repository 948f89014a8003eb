"""``trunkstab view --serve-web`` listens where it is told: 127.0.0.1 unless ``--bind`` says.

(Issue 15, with the C3D work: the served recordings are a participant's.) The command runs in
a child process on free ports; while it serves, the kernel's table of listening TCP sockets
(/proc/net/tcp, tcp6) is read for those ports, independent of the command's own output. After
Ctrl-C (SIGINT) nothing may listen on them any more (the web viewer's process is stopped too).
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from pipeline.ingest import IngestResult, TrialSignals
from pipeline.io.ingest_out import log_signals
from pipeline.io.mcap_log import McapLog
from pipeline.signals.filters import Channels

pytestmark = pytest.mark.skipif(not Path("/proc/net/tcp").exists(),
                                reason="reads the kernel's socket table (Linux)")


@pytest.fixture(scope="module")
def mcap(tmp_path_factory) -> Path:
    rng = np.random.default_rng(0)
    ch, imu = ("multifidus_r",), ("imu_c7", "imu_t11", "imu_s1")
    ts = TrialSignals(task="stand", run=1, path=Path("sub-77_task-stand_run-1.c3d"),
                      raw_v=Channels(rng.normal(0, 2e-5, (1, 2000)), 1000.0, ch, ("V",)),
                      envelope_v=Channels(np.abs(rng.normal(1e-4, 2e-5, (1, 2000))), 1000.0,
                                          ch, ("V",)),
                      imu_deg=Channels(rng.normal(0, 5, (3, 200)), 100.0, imu, ("deg",) * 3))
    res = IngestResult(participant_id="sub-77", tasks={}, channels=list(ch), params={},
                       mvc={"multifidus_r": {"value": 3e-4, "units": "V",
                                             "trial": "stand_run-1"}}, trials=[ts])
    path = tmp_path_factory.mktemp("bind") / "sub-77_signals.mcap"
    with McapLog(path) as log:
        log_signals(log, res, envelope_rate_hz=10.0, raw=True)
    return path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listeners(ports: set[int]) -> set[tuple[str, int]]:
    """(address, port) of the listening TCP sockets on ``ports`` (kernel table, state 0A)."""
    out = set()
    for table, family in (("/proc/net/tcp", socket.AF_INET), ("/proc/net/tcp6", socket.AF_INET6)):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] != "0A":
                continue
            hexaddr, hexport = fields[1].split(":")
            port = int(hexport, 16)
            if port not in ports:
                continue
            raw = bytes.fromhex(hexaddr)
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            out.add((socket.inet_ntop(family, raw), port))
    return out


def _ctrl_c_enabled() -> None:
    # the child as a terminal starts it: a suite launched as a background job of a
    # non-interactive shell (nohup ... &) hands its children SIGINT ignored, and a Python
    # started with SIGINT ignored keeps ignoring it (no KeyboardInterrupt on Ctrl-C)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _serve(mcap: Path, *extra: str):
    web, grpc = _free_port(), _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "pipeline.cli.view", "view",
                             "--mcap", str(mcap), "--serve-web", "--serve-seconds", "60",
                             "--web-port", str(web), "--grpc-port", str(grpc), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_ctrl_c_enabled)
    line = proc.stdout.readline()          # printed once both listen and the data are sent
    return proc, web, grpc, line


def _stop(proc) -> str:
    proc.send_signal(signal.SIGINT)        # Ctrl-C
    _, err = proc.communicate(timeout=30)
    return err


def test_served_on_loopback_by_default(mcap):
    proc, web, grpc, line = _serve(mcap)
    try:
        assert line.startswith("serving sub-77 on 127.0.0.1: open http://127.0.0.1:"), line
        assert _listeners({web, grpc}) == {("127.0.0.1", web), ("127.0.0.1", grpc)}
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read(4096).lower()
    finally:
        err = _stop(proc)
    assert proc.returncode == 0 and "warning" not in err
    deadline = time.monotonic() + 10
    while _listeners({web, grpc}) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _listeners({web, grpc}) == set()     # the web viewer's process stopped with it


def test_bind_shares_on_purpose_with_a_warning(mcap):
    proc, web, grpc, line = _serve(mcap, "--bind", "0.0.0.0")
    try:
        assert line.startswith("serving sub-77 on 0.0.0.0 (shared with the network)"), line
        assert _listeners({web, grpc}) == {("0.0.0.0", web), ("0.0.0.0", grpc)}
    finally:
        err = _stop(proc)
    assert ("trunkstab view: warning: --bind 0.0.0.0: the web viewer and the recording's data "
            "are served to the network at 0.0.0.0 without authentication") in err


def test_bind_must_be_an_ip_address(mcap, capsys):
    from pipeline.cli.view import main

    assert main(["view", "--mcap", str(mcap), "--serve-web", "--bind", "lab-pc"]) == 2
    assert "--bind: 'lab-pc' is not an IP address" in capsys.readouterr().err
