"""Python code run in a fresh interpreter at the repository root, for tests whose failure could be a crash
(a negative return code instead of a dead pytest) or that send the child Ctrl-C."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass

from tests.helpers import REPO_ROOT

# The child prints this line, flushed, right before the call the test interrupts.
START_LINE = "start"


def run_python(code: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Runs code in a fresh interpreter at the repository root (a crash shows as a negative return code)."""
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout
    )


@dataclass
class Interrupted:
    """What a child did after SIGINT: its return code, output, and the seconds from the signal to its exit."""

    returncode: int
    stdout: str
    stderr: str
    seconds: float


def interrupt_after_start(code: str, delay: float = 0.5, timeout: float = 120, argv: list[str] | None = None):
    """Runs code (or the command `argv`), waits for its START_LINE, sends SIGINT `delay` seconds later and
    returns an Interrupted record once the child has exited."""
    command = argv or [sys.executable, "-c", textwrap.dedent(code)]
    proc = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline().strip()
        assert line == START_LINE, (line, proc.stderr.read() if proc.poll() is not None else "")
        time.sleep(delay)
        sent = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=timeout)
        return Interrupted(proc.returncode, out, err, time.perf_counter() - sent)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
