"""Progress on stderr: a bar on a terminal, plain lines elsewhere (no carriage returns in a log)."""

from __future__ import annotations

import argparse
import io
import sys
import time

import pdg_pin.cli._options as options


def _args():
    return argparse.Namespace(json=False, quiet=False)


def test_progress_is_plain_lines_when_stderr_is_no_terminal(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    with options.progress_bar(_args(), total=3, desc="sweeping planar2", unit="cell") as update:
        assert update is not None
        update(1)
        time.sleep(1.2)  # past the delay before anything is shown
        update(1)
        update(1)
    text = err.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert lines[0] == "sweeping planar2: 2/3 cell (67 %)" and lines[-1] == "sweeping planar2: 3/3 cell (100 %)"
    assert len(lines) == 2


def test_phases_of_the_bounds_are_plain_lines_too(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    with options.phase_bars(_args(), "planar2") as update:
        assert update is not None
        update("sampling", 0, 10)
        time.sleep(1.2)
        update("sampling", 10, 10)
        update("refining", 5, 5)
    assert "\r" not in err.getvalue() and "sampling planar2: 10/10 conf (100 %)" in err.getvalue()


def test_a_quick_task_shows_nothing(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    with options.progress_bar(_args(), total=3, desc="quick", unit="cell") as update:
        for _ in range(3):
            update(1)
    assert err.getvalue() == ""
