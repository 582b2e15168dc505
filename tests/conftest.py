import os
import signal
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class Interrupt(BaseException):
    """What the ``interrupt`` fixture's handler raises: a KeyboardInterrupt that came after the
    call under test would end the pytest session."""


@pytest.fixture
def interrupt():
    """A "Ctrl-C" for the test: SIGUSR1 raises :class:`Interrupt` in the main thread while the
    test runs. Yields the exception class."""

    def handler(signum, frame):
        raise Interrupt

    previous = signal.signal(signal.SIGUSR1, handler)
    try:
        yield Interrupt
    finally:
        signal.signal(signal.SIGUSR1, previous)
