"""One clear line instead of a traceback (issue 29, class 3): bad cluster arguments and an address that
is not a Dask scheduler are one line naming the argument, the value and the allowed range, exit 2."""

from __future__ import annotations

import http.server
import threading

import pytest

from harness.run.cluster import MAX_LOCAL_WORKERS
from tests.helpers.cli import bvhbench, suite_text


def one_line_exit_2(out, *words):
    """The CLI failed with status 2 and one stderr line holding every word, no traceback."""
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    for word in words:
        assert word in out.stderr, (word, out.stderr)


@pytest.fixture
def suite_file(tmp_path):
    path = tmp_path / "good.toml"
    path.write_text(suite_text("good", '["naive"]'))
    return path


@pytest.mark.parametrize(
    "args, words",
    [
        (["--cluster", f"local:{MAX_LOCAL_WORKERS + 1}"], ["local:", str(MAX_LOCAL_WORKERS)]),
        (["--cluster", "local:1000000000"], ["local:1000000000", str(MAX_LOCAL_WORKERS)]),
        (["--cluster", "tcp://127.0.0.1:9", "--cluster-timeout", "inf"], ["--cluster-timeout", "inf", "86400"]),
        (["--cluster", "tcp://127.0.0.1:9", "--cluster-timeout", "nan"], ["--cluster-timeout", "nan"]),
        (["--cluster", "tcp://127.0.0.1:9", "--cluster-timeout=-1"], ["--cluster-timeout", "-1"]),
        (["--cluster", "local:1", "--cpu-workers-per-host", "0"], ["--cpu-workers-per-host", "0"]),
    ],
)
def test_bad_cluster_arguments_are_one_line(tmp_path, suite_file, args, words):
    out = bvhbench("run", "--suite", str(suite_file), "--out", str(tmp_path / "out"), "--no-progress", *args)
    if "--cpu-workers-per-host" in args:  # an argparse usage error: its usage line, then the error line
        assert out.returncode == 2 and "Traceback" not in out.stderr and all(w in out.stderr for w in words)
        return
    one_line_exit_2(out, *words)


def test_an_address_that_is_not_a_dask_scheduler_is_one_line(tmp_path, suite_file):
    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        out = bvhbench(
            "run",
            "--suite",
            str(suite_file),
            "--out",
            str(tmp_path / "out"),
            "--no-progress",
            "--cluster",
            address,
            "--cluster-timeout",
            "5",
        )
    finally:
        server.shutdown()
    one_line_exit_2(out, address, "Dask scheduler")
