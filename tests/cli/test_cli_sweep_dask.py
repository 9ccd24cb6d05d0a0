"""``pdg sweep --dask-scheduler``: a port that accepts but never answers, and a scheduler
without workers, end within --dask-timeout with a line saying what is missing."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from pdg_pin.cli import main

pytest.importorskip("distributed", reason="--dask-scheduler needs distributed (pdg_pin[dask])")

SWEEP = [
    "sweep",
    "planar2",
    "--method",
    "4",
    "--param",
    "alpha=1.5",
    "--duration",
    "0.2",
    "--quiet",
    "--samples",
    "64",
    "--no-refine",
    "--dask-timeout",
    "1",
]


@pytest.fixture
def silent_port():
    """A TCP port that accepts connections and never sends a byte."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held = []

    def accept():
        while True:
            try:
                held.append(server.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    yield server.getsockname()[1]
    server.close()
    for connection in held:
        connection.close()


def test_a_port_that_never_answers(capsys, tmp_path, silent_port):
    began = time.monotonic()
    code = main([*SWEEP, "--dask-scheduler", f"tcp://127.0.0.1:{silent_port}", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2 and time.monotonic() - began < 15
    assert "accepted the connection but did not answer in 1 s" in err
    assert err.strip().splitlines()[-1].startswith("pdg: error: ")
    assert not (tmp_path / "s").exists()


def test_a_scheduler_without_workers(capsys, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        began = time.monotonic()
        code = main([*SWEEP, "--dask-scheduler", cluster.scheduler_address, "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2 and time.monotonic() - began < 15
    assert "has no workers after 1 s" in err and "dask worker" in err
    assert not (tmp_path / "s").exists()
