"""Test-session set-up shared by every test file."""

from __future__ import annotations

import os
import signal

import pytest

# Tests run with load-independent QP budgets (iteration caps, rnnctl.budget's offline mode),
# inherited by the subprocesses they start; a test of the real-time mode sets it itself.
os.environ.setdefault("RNNCTL_BUDGET", "offline")


@pytest.fixture(autouse=True, scope="session")
def _ctrl_c_raises_keyboard_interrupt():
    """Ctrl-C tests need Python's own SIGINT handler. A suite started in the background
    (``cmd &`` under ``nohup``) inherits SIGINT ignored, and Python then keeps it ignored."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def sigint_default() -> None:
    """``preexec_fn`` of a child that must take Ctrl-C (SIGINT not inherited as ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
