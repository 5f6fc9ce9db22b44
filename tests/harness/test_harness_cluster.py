"""`bvhbench run --cluster` on a real local Dask cluster (two worker processes, cpu backend, tiny suites): the
cluster measures the serial run's configurations with no duplicate, skips what is stored, survives a worker
killed mid-task and resumes; a bad address fails with one line; and the planning and worker checks."""

from __future__ import annotations

import os
import signal

import pytest

from harness.run import cluster
from harness.cli import main as cli_main
from harness.report.summaries import shared_cpu_rows
from harness.run.results_store import read_results
from harness.run.runner import error_scene, gallery_scene, run_suite
from harness.run.suite import parse_suite
from tests.helpers.cli import bvhbench

SUITE = """
name = "cluster"
[timing]
warmup = 0
min_repeats = 2
max_repeats = 2
[accuracy]
pixels = 16
views = 1
reference_step = 0.25
[report]
gallery_views = 1
[axes]
image = [[24, 24]]

[[group]]
name = "four views, three configurations each"
dataset = ["aneurism"]
size = [48]
builder = ["naive", "lbvh"]
mode = ["range", "vote"]
rotations = [[0, 0, 0], [30, 0, 0], [0, 30, 0], [0, 0, 30]]

[[group]]
name = "second volume"
dataset = ["nbody"]
size = [32]
builder = ["naive", "lbvh"]
mode = ["range"]
rotations = [[0, 0, 0], [0, 45, 0]]
"""
SILENT = {"progress": False, "log": lambda *_: None}


@pytest.fixture(scope="module")
def suite_file(tmp_path_factory):
    """The module's suite as a TOML file (for the CLI)."""
    path = tmp_path_factory.mktemp("suite") / "cluster.toml"
    path.write_text(SUITE)
    return path


@pytest.fixture(scope="module")
def serial(tmp_path_factory, dataset_cache):
    """The suite measured by the serial runner: the reference set of configurations."""
    out = tmp_path_factory.mktemp("serial")
    summary = run_suite(parse_suite(SUITE), out, backends=["cpu"], **SILENT)
    assert summary.failed == 0 and summary.measured == summary.planned
    return read_results(out)


def assert_measured_once(rows, expected_keys, repeats=2):
    """Every expected configuration is stored once: `repeats` ok rows from one run, no other configuration."""
    assert set(rows["config_key"]) == set(expected_keys)
    assert (rows["status"] == "ok").all(), rows.loc[rows["status"] != "ok", "error"].tolist()
    assert not rows.duplicated(["config_key", "repeat"]).any()
    per_config = rows.groupby("config_key").agg(n=("repeat", "size"), runs=("run_id", "nunique"))
    assert (per_config["n"] == repeats).all() and (per_config["runs"] == 1).all()


def test_cluster_run_measures_the_serial_set_and_skips_it_next_time(serial, suite_file, tmp_path, dataset_cache):
    handle = cluster.connect("local:2", cpu_workers_per_host=2, log=lambda *_: None)
    try:
        address = handle.client.scheduler.address
        out = tmp_path / "cluster"
        args = [
            "run",
            "--suite",
            str(suite_file),
            "--out",
            str(out),
            "--no-progress",
            "--backend",
            "cpu",
            "--cluster",
            address,
        ]
        assert cli_main(args) == 0
        rows = read_results(out)
        assert_measured_once(rows, serial["config_key"].unique())
        assert rows["cluster_worker"].nunique() == 2  # both workers measured
        assert set(rows["machine_id"]) == set(serial["machine_id"])  # this host, described as the serial run does
        for column in ("hostname", "cpu", "cpu_count", "engine_threads", "gpu", "gpu_driver", "commit"):
            assert rows[column].notna().all(), column
        assert (rows["cpu_workers_on_host"] == 2).all() and len(shared_cpu_rows(rows)) == len(rows)
        report = (out / "index.html").read_text()
        assert f"Shared CPU: {rows['config_key'].nunique()} cpu-backend configurations" in report
        for column in ("ref_rmse", "render_png", "tree_npz"):  # the serial run's choice of views and builds

            def chosen(f, column=column):
                return set(f.loc[f[column].notna(), "config_key"])

            assert chosen(rows) == chosen(serial), column
        for rel in rows["render_png"].dropna().tolist() + rows["tree_npz"].dropna().tolist():
            assert (out / rel).is_file(), rel
        again = cluster.run_on_cluster(parse_suite(SUITE), out, handle, backends=["cpu"], **SILENT)
        assert again.planned == again.skipped == rows["config_key"].nunique()  # a second cluster run measures nothing
        assert len(read_results(out)) == len(rows)
    finally:
        handle.close()
    again = run_suite(parse_suite(SUITE), out, backends=["cpu"], **SILENT)
    assert again.skipped == again.planned  # and so does a serial run on the same machine


def test_killed_worker_loses_nothing_after_a_resume(serial, tmp_path, dataset_cache):
    suite = parse_suite(SUITE)
    out = tmp_path / "killed"
    events, killed = [], []

    def kill_on_first_result(message):
        """SIGKILLs the worker that posts the run's first finished configuration, in the middle of its task."""
        events.append(message)
        if not killed:
            killed.append(message["pid"])
            os.kill(message["pid"], signal.SIGKILL)

    handle = cluster.connect("local:2", log=lambda *_: None)  # the default: one worker times cpu configurations
    try:
        first = cluster.run_on_cluster(suite, out, handle, backends=["cpu"], on_event=kill_on_first_result, **SILENT)
    finally:
        handle.close()
    assert killed and _exited(killed[0])
    lost = {k for e in events if e["pid"] == killed[0] for k in e["config_keys"]}
    redone = {k for e in events if e["pid"] != killed[0] for k in e["config_keys"]}
    assert lost and lost <= redone  # the killed worker's finished configurations were measured again elsewhere
    second = run_suite(suite, out, backends=["cpu"], **SILENT)  # resume
    assert first.measured + second.measured == second.planned == first.planned
    rows = read_results(out)
    assert_measured_once(rows, serial["config_key"].unique())
    cluster_rows = rows[rows["run_id"] == first.run_id]
    assert (cluster_rows["cpu_workers_on_host"] == 1).all() and shared_cpu_rows(rows).empty
    assert set(cluster_rows["cluster_worker"]) == {"local-0"}  # only the CPU worker timed cpu configurations


def _exited(pid: int) -> bool:
    """Whether a process is gone or has exited without being reaped yet."""
    try:
        with open(f"/proc/{pid}/status") as status:
            return any(line.startswith("State:") and "Z" in line for line in status)
    except FileNotFoundError:
        return True


def test_bad_cluster_address_fails_with_one_line(suite_file, tmp_path):
    out = str(tmp_path / "out")
    done = bvhbench(
        "run",
        "--suite",
        str(suite_file),
        "--out",
        out,
        "--no-progress",
        "--cluster",
        "tcp://127.0.0.1:9",
        "--cluster-timeout",
        "2",
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bvhbench run: cannot reach a Dask scheduler at"), done.stderr
    assert not (tmp_path / "out").exists()
    for spec in ("local:0", "local:two"):
        with pytest.raises(cluster.ClusterError, match="local:N"):
            cluster.connect(spec)


def test_local_workers_are_pinned_one_per_gpu_with_one_cpu_worker():
    specs = cluster.local_worker_specs(3, ["2", "5"], cpu_workers_per_host=1)
    options = [s["options"] for s in specs.values()]
    assert [o["env"]["CUDA_VISIBLE_DEVICES"] for o in options] == ["2", "5", ""]
    assert [o["resources"] for o in options] == [{"GPU": 1, "CPU": 1}, {"GPU": 1}, {}]
    assert all(o["nthreads"] == 1 and o["memory_limit"] == 0 for o in options)
    cpu_only = cluster.local_worker_specs(2, [], cpu_workers_per_host=2)
    assert [s["options"]["resources"] for s in cpu_only.values()] == [{"CPU": 1}, {"CPU": 1}]


def worker(name, host="h", commit="c", backends=("cpu", "cuda"), resources=None, gpu="0"):
    """A WorkerInfo as a worker would report it."""
    return cluster.WorkerInfo(
        address=f"tcp://{name}",
        name=name,
        pid=1,
        hostname=host,
        machine_id="m",
        commit=commit,
        engine_threads=8,
        cpu_count=8,
        backends=backends,
        resources=resources if resources is not None else {"GPU": 1},
        gpu_device=gpu,
    )


def test_worker_checks_refuse_other_commits_shared_cards_and_missing_resources():
    good = [
        worker("a", resources={"GPU": 1, "CPU": 1}, gpu="0"),
        worker("b", gpu="1"),
        worker("c", host="g", resources={"CPU": 1}, gpu=""),
    ]
    assert cluster.check_workers(good, "c", ["cpu", "cuda"]) == {"h": 1, "g": 1}
    refusals = {
        "runs commit": ([worker("a", commit="d")], ["cuda"]),
        "share GPU 0": ([worker("a"), worker("b")], ["cuda"]),
        "not pinned": ([worker("a", gpu="0,1")], ["cuda"]),
        "no cuda backend": ([worker("a", backends=("cpu",))], ["cuda"]),
        "resource CPU": ([worker("a")], ["cpu", "cuda"]),
    }
    for reason, (workers, backends) in refusals.items():
        with pytest.raises(cluster.ClusterError, match=reason):
            cluster.check_workers(workers, "c", backends)


def test_plan_cuts_whole_views_per_worker_and_keeps_the_serial_choice_of_views():
    suite = parse_suite(SUITE)
    todo = suite.configurations(backends=["cpu"])
    work = cluster.plan(todo, {"cpu": 2}, gallery_limit=1, error_limit=1)
    assert [len(t) for t in work.tasks] == [3, 3, 3, 3, 2, 2]  # 4 views x 3 on one volume, 2 views x 2 on the other
    assert sorted(c.key for t in work.tasks for c in t) == sorted(c.key for c in todo)
    assert all(len({c.view_key for c in t}) == 1 for t in work.tasks)  # two tasks per worker and volume
    first_rotation = {"gallery": [todo[0].rotation], "error": [todo[0].rotation]}
    assert work.gallery_views == {
        gallery_scene(todo[0]): first_rotation["gallery"],
        gallery_scene(todo[-1]): first_rotation["gallery"],
    }
    assert work.error_views == {
        error_scene(todo[0]): first_rotation["error"],
        error_scene(todo[-1]): first_rotation["error"],
    }
    two = cluster.plan(todo, {"cpu": 2}, gallery_limit=2, error_limit=3)
    assert two.gallery_views[gallery_scene(todo[0])] == [todo[0].rotation, todo[1].rotation]
    assert len(two.error_views[error_scene(todo[0])]) == 3
    many = cluster.plan(todo, {"cpu": 1}, 1, 1)
    assert [len(t) for t in many.tasks] == [6, 6, 2, 2]
