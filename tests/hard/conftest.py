"""Every hard case must end: a test that runs longer than HANG_S seconds fails as a hang."""

import os
import signal
import sys

import pytest

# the helpers of tests/ (closed forms, mesh generators) import from here too
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

HANG_S = 90


@pytest.fixture(autouse=True)
def no_hang():
    if not hasattr(signal, "SIGALRM"):  # pragma: no cover - Windows
        yield
        return

    def hang(signum, frame):
        raise TimeoutError("hard case did not finish within {} s (a hang)".format(HANG_S))

    previous = signal.signal(signal.SIGALRM, hang)
    signal.alarm(HANG_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
