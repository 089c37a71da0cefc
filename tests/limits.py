"""A wall-clock limit for a test's call (SIGALRM; the main thread only): a hang becomes a
failure naming what took too long, instead of a stalled suite."""

import signal
from contextlib import contextmanager


@contextmanager
def time_limit(seconds: int, what: str = "the call"):
    """Raise TimeoutError in the block after `seconds` (whole seconds) of wall time."""
    def timeout(signum, frame):
        raise TimeoutError(f"{what} took more than {seconds} s")
    old = signal.signal(signal.SIGALRM, timeout)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
