import re
import signal
import subprocess
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

import sasc

# Property tests (test_properties.py) are reproducible: the examples depend only on the test's
# name (derandomize), nothing is stored between runs, and no example has a deadline.
settings.register_profile("sasc", max_examples=100, deadline=None, derandomize=True, database=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile("sasc")


@pytest.fixture
def paper():
    return sasc.Problem.paper()


def paper_step(x, u, M=0.6, m=0.3, l=0.35, g=9.81, tau=0.05):
    """Transcription of the paper's eqs. (15)-(18), independent of the C++ core."""
    x = np.asarray(x, dtype=float)
    s, c = np.sin(x[..., 0]), np.cos(x[..., 0])
    w2 = x[..., 1] ** 2
    f = x.copy()
    f[..., 0] = x[..., 0] + tau * x[..., 1]
    f[..., 1] = x[..., 1] + tau * (u * c - (M + m) * g * s + m * l * c * s * w2) / (m * l * c**2 - (M + m) * l)
    f[..., 2] = x[..., 2] + tau * x[..., 3]
    f[..., 3] = x[..., 3] + tau * (u + m * l * s * w2 - m * g * c * s) / (M + m - m * c**2)
    return f


def signal_when_ready(args, delay=0.5, sig=signal.SIGINT, timeout=20, until=None):
    """Start `args`, wait for its first line ("ready"), send `sig` after `delay` seconds, or, with
    `until` (a function), as soon as until() is true (polled every 10 ms, for at most `timeout`
    seconds: a loaded machine changes how long the child takes, not what the test sees).

    Returns (exit code, seconds from the signal to the exit, stdout after "ready", stderr).
    """
    with subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        try:
            assert proc.stdout.readline().strip() == "ready"
            if until is None:
                time.sleep(delay)
            else:
                deadline = time.monotonic() + timeout
                while not until() and time.monotonic() < deadline and proc.poll() is None:
                    time.sleep(0.01)
            sent = time.monotonic()
            proc.send_signal(sig)
            proc.wait(timeout=timeout)
            seconds = time.monotonic() - sent
        finally:
            if proc.poll() is None:
                proc.kill()
        out, err = proc.communicate()
    return proc.returncode, seconds, out, err


def stopped_in(message):
    """The iteration a solver's message says the run stopped in (1-based; 0 for iLQR's "before the
    first iteration"), for the counting-rule tests of SASC, the estimator and iLQR/DDP."""
    if "before the first iteration" in message:
        return 0
    for pattern in (r"diverged at iteration (\d+)", r"converged in (\d+) iterations", r"max_iter = (\d+)",
                    r"ran (\d+) iterations"):
        m = re.search(pattern, message)
        if m:
            return int(m.group(1))
    raise AssertionError(f"no iteration named in {message!r}")
