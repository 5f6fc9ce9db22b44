"""One clear line instead of a traceback (issue 29, classes 3 and 4): cluster arguments, an unusable
--out (a file, read-only, too little free space), a full disk mid-run, and Ctrl-C while the report is
written. The CLI prints one line naming the argument, the value and the allowed range, and exits 2
(130 for Ctrl-C); rows stored before a write failure are kept and a resume adds none twice."""

from __future__ import annotations

import errno
import http.server
import threading
from types import SimpleNamespace

import pytest

from harness import cli
from harness.run import output_dir, results_store
from harness.run.cluster import MAX_LOCAL_WORKERS
from harness.run.output_dir import RESUME_HINT, OutputDirError, check_output_dir
from harness.run.results_store import ResultsStore
from tests.helpers.cli import bvhbench, suite_text

# Four quick configurations (naive and lbvh, two views) that measure successfully.
FOUR_CONFIGURATIONS = suite_text("four", '["naive", "lbvh"]', "rotations = [[0, 0, 0], [0, 90, 0]]", 32, (32, 32))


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


def test_out_that_is_a_file_is_one_line(tmp_path, suite_file):
    target = tmp_path / "a-file"
    target.write_text("x")
    out = bvhbench("run", "--suite", str(suite_file), "--out", str(target), "--no-progress")
    one_line_exit_2(out, "--out", str(target), "not a directory")
    out = bvhbench("report", str(tmp_path), "--out", str(target))
    one_line_exit_2(out, "--out", str(target))


def test_out_that_cannot_be_written_is_refused(tmp_path, monkeypatch):
    """A read-only file system (EROFS, also under root, where chmod does not bite) is refused before measuring."""

    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(output_dir.tempfile, "NamedTemporaryFile", read_only)
    with pytest.raises(OutputDirError, match="Read-only file system"):
        check_output_dir(tmp_path / "out")


def test_out_without_free_space_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(output_dir.shutil, "disk_usage", lambda path: SimpleNamespace(free=1 << 20))
    with pytest.raises(OutputDirError, match="1.0 MiB free"):
        check_output_dir(tmp_path)


def test_full_disk_mid_run_is_one_line_and_a_resume_completes(tmp_path, monkeypatch, capsys, dataset_cache):
    """ENOSPC on the second part: one line with the resume hint, exit 2; the first part's rows are kept,
    and running again measures only what was missing, each configuration once."""
    suite = tmp_path / "two.toml"
    suite.write_text(FOUR_CONFIGURATIONS)
    out = tmp_path / "out"
    real_write = results_store.write_frame
    calls = []

    def fill_disk_on_second_part(frame, path, folded=None):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real_write(frame, path, folded)

    monkeypatch.setattr(results_store, "write_frame", fill_disk_on_second_part)
    monkeypatch.setattr("harness.run.runner.FLUSH_SECONDS", 0)
    code = cli.main(["run", "--suite", str(suite), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and RESUME_HINT in err[0], err
    kept = ResultsStore(out).read()
    assert 0 < len(kept)
    monkeypatch.setattr(results_store, "write_frame", real_write)
    assert cli.main(["run", "--suite", str(suite), "--out", str(out), "--no-progress"]) == 0
    rows = ResultsStore(out).read()
    assert rows["config_key"].is_unique and len(rows) == 4
    assert set(kept["row_id"]) <= set(rows["row_id"])


def test_ctrl_c_while_the_report_is_written_exits_130_in_one_line(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("harness.run_cli.write_report", interrupted)  # the name `bvhbench report` calls
    assert cli.main(["report", str(tmp_path)]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "interrupted" in err[0]


def test_resume_removes_temporaries_left_by_a_killed_writer(tmp_path):
    """A SIGKILL before a part's rename leaves `.part-*.parquet.tmp`; the next run's store removes it."""
    store = ResultsStore(tmp_path)
    store.append([{"config_key": "a", "status": "ok"}])
    leftovers = [store.parts_dir / ".part-20261219T000000-dead.parquet.tmp", tmp_path / ".results.parquet.tmp"]
    for path in leftovers:
        path.write_bytes(b"partial")
    assert sorted(store.remove_temporaries()) == sorted(leftovers)
    assert not any(path.exists() for path in leftovers) and len(store.read()) == 1
