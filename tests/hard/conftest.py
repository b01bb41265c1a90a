"""Every hard case must end: a test that runs longer than HANG_S seconds fails as a hang."""

import signal

import pytest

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
