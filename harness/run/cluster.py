"""`bvhbench run --cluster local:N | ADDRESS`: a suite's configurations measured on a Dask distributed cluster.

The driver (the `bvhbench run` process) plans the work, hands it to Dask and is the only writer of the results
store, so the store stays the one truth even when the workers sit on other hosts without a shared disk:

- **Tasks.** The configurations still to measure are grouped as the serial runner groups them (volume, backend,
  brick size; then views, which share a naive reference image) and each group is cut into tasks of consecutive
  views, about TASKS_PER_SLOT tasks per worker that can take the backend (at most MAX_VIEWS_PER_TASK views each),
  so a large volume is loaded and uploaded once per task, not once per configuration. A task runs on one worker with the
  serial runner's own code (`Runner.measure`) and returns its rows and the files it wrote (renders, difference
  images, saved builds); the driver writes both. Rows land only when their task has finished: a worker killed
  mid-task leaves no half-done rows, and Dask re-queues the task on another worker (or on the restarted one).
- **Exclusive resources.** A cuda configuration needs the worker resource ``GPU`` (one per worker, the worker
  pinned to one card with CUDA_VISIBLE_DEVICES), a cpu configuration the resource ``CPU``; a worker takes one
  task at a time. ``local:N`` gives ``CPU`` to `cpu_workers_per_host` workers (default 1, so CPU timings do not
  disturb each other); rows record how many workers of their host held ``CPU`` (``cpu_workers_on_host``) and the
  report marks cpu rows measured with more than one.
- **Machine info.** Each row carries its worker's `machine_info()` (host, CPU, GPU, driver, machine_id), the
  worker's name (``cluster_worker``) and its card (``gpu_device``). Configurations measured before at this
  commit on any machine of the cluster are skipped unless `force`, as the serial runner skips its own.
- **Progress.** Workers post an event per finished configuration; the driver's bar counts configurations
  done/total across the cluster (a re-queued configuration is counted once).
"""

from __future__ import annotations

import logging
import os
import shutil
import socket
import tempfile
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from datasets_gen import cache
from harness.run.machine_info import NOT_AVAILABLE, _nvidia_smi, commit_info, machine_info
from harness.run.runner import Runner, RunSummary, _Flusher, _group, error_scene, gallery_scene, new_run_id
from harness.run.suite import Configuration, Suite

LOCAL_PREFIX = "local:"
MAX_LOCAL_WORKERS = 256  # worker processes `local:N` may start on one host
CONNECT_TIMEOUT_S = 10.0
MAX_CONNECT_TIMEOUT_S = 86400.0  # --cluster-timeout: at most a day
# A Dask scheduler opens every connection with its handshake: a message of a few dozen bytes, sent at once.
HANDSHAKE_TIMEOUT_S = 5.0
MAX_HANDSHAKE_BYTES = 1 << 20
MAX_VIEWS_PER_TASK = 16
TASKS_PER_SLOT = 2  # tasks per worker and (volume, backend, brick size): uneven views still balance
PROGRESS_TOPIC = "bvhbench-progress"
BACKEND_RESOURCE = {"cuda": "GPU", "cpu": "CPU"}  # the worker resource each backend's configurations need
# Dask's nanny sets these in its workers unless they are set already (the thread counts to 1, a 64 KiB malloc
# trim threshold); local:N workers keep this process's environment instead (unset: OpenMP uses every core), so
# cluster and serial timings run the engine alike.
NANNY_ENVIRON = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_")


class ClusterError(Exception):
    """A cluster that cannot be started, reached or used; the message is one line for the user."""


@dataclass
class ClusterHandle:
    """A connected Dask client and, for `local:N`, the cluster this process started."""

    client: object
    spec: str
    local: object = None

    def close(self) -> None:
        """Disconnects; stops the workers and scheduler if this process started them."""
        self.client.close()
        if self.local is not None:
            self.local.close()


@dataclass(frozen=True)
class WorkerInfo:
    """What a worker reports about itself (see _probe)."""

    address: str
    name: str
    pid: int
    hostname: str
    machine_id: str
    commit: str
    engine_threads: int | None
    cpu_count: int
    backends: tuple
    resources: dict
    gpu_device: str | None


@dataclass
class ClusterPlan:
    """The tasks of a cluster run and what every task needs to know about the others."""

    tasks: list = field(default_factory=list)  # lists of configurations, in suite order
    gallery_views: dict = field(default_factory=dict)  # gallery scene -> the rotations a serial run would render
    error_views: dict = field(default_factory=dict)  # error scene -> the rotations a serial run would check


def local_gpu_devices() -> list[str]:
    """The CUDA devices `local:N` may pin workers to: this process's CUDA_VISIBLE_DEVICES, else every card
    nvidia-smi lists (none without nvidia-smi)."""
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None:
        return [d.strip() for d in visible.split(",") if d.strip()]
    names, _ = _nvidia_smi()
    return [] if names == NOT_AVAILABLE else [str(i) for i in range(len(names.split("; ")))]


def local_worker_specs(workers: int, gpu_devices: list[str], cpu_workers_per_host: int = 1) -> dict:
    """Nanny options of `local:N`: worker i is pinned to gpu_devices[i] with resource GPU=1 (workers past the
    cards see no GPU), and the first `cpu_workers_per_host` workers hold CPU=1. One thread per worker and no
    memory limit (a 2048^3 volume would trip Dask's default share of RAM)."""
    specs = {}
    for i in range(workers):
        resources = {}
        if i < len(gpu_devices):
            resources["GPU"] = 1
        if i < cpu_workers_per_host:
            resources["CPU"] = 1
        env = {"CUDA_VISIBLE_DEVICES": gpu_devices[i] if i < len(gpu_devices) else ""}
        specs[f"local-{i}"] = {
            "options": {
                "nthreads": 1,
                "resources": resources,
                "env": env,
                "memory_limit": 0,
                "host": "127.0.0.1",
                "silence_logs": logging.ERROR,
                "name": f"local-{i}",
            }
        }
    return specs


def parse_local(spec: str) -> int | None:
    """N of 'local:N' (N >= 1); None for a scheduler address; ClusterError for a malformed local spec."""
    if not spec.startswith(LOCAL_PREFIX):
        return None
    count = spec[len(LOCAL_PREFIX) :]
    if not count.isdigit() or not 1 <= int(count) <= MAX_LOCAL_WORKERS:
        raise ClusterError(
            f"--cluster {spec!r}: expected local:N with N a number of worker processes in [1, {MAX_LOCAL_WORKERS}]"
        )
    return int(count)


def connect(spec: str, cpu_workers_per_host: int = 1, timeout: float = CONNECT_TIMEOUT_S, log=print) -> ClusterHandle:
    """Starts `local:N` (N worker processes on this host) or connects to the Dask scheduler at an address and
    waits for its first worker; raises ClusterError with a one-line reason when neither works."""
    # dask and distributed are imported only for --cluster: the serial runner neither pays for them nor needs them
    import dask
    from distributed import Client, Nanny, Scheduler, SpecCluster

    if cpu_workers_per_host < 1:
        raise ClusterError(f"--cpu-workers-per-host must be at least 1, got {cpu_workers_per_host}")
    if not 0 < timeout <= MAX_CONNECT_TIMEOUT_S:
        raise ClusterError(f"--cluster-timeout must be in (0, {MAX_CONNECT_TIMEOUT_S:g}] seconds, got {timeout!r}")
    workers = parse_local(spec)
    if workers is not None:
        gpus = local_gpu_devices()
        specs = local_worker_specs(workers, gpus, cpu_workers_per_host)
        idle = [name for name, s in specs.items() if not s["options"]["resources"]]
        if idle:
            log(
                f"cluster {spec}: {len(idle)} of {workers} workers get neither a GPU ({len(gpus)} here) nor a CPU "
                f"slot (--cpu-workers-per-host {cpu_workers_per_host}) and stay idle"
            )
        for s in specs.values():
            s["cls"] = Nanny
        try:
            with dask.config.set({f"distributed.nanny.pre-spawn-environ.{k}": None for k in NANNY_ENVIRON}):
                local = SpecCluster(
                    workers=specs,
                    scheduler={"cls": Scheduler, "options": {"host": "127.0.0.1", "dashboard_address": None}},
                    silence_logs=logging.ERROR,
                )
        except Exception as err:
            raise ClusterError(f"cannot start the local cluster {spec}: {type(err).__name__}: {err}") from err
        return ClusterHandle(Client(local), spec, local)
    try:
        _check_handshake(spec, min(timeout, HANDSHAKE_TIMEOUT_S))
        client = Client(spec, timeout=timeout)
    except (OSError, ValueError, TypeError) as err:
        raise ClusterError(f"cannot reach a Dask scheduler at {spec!r}: {_one_line(err)}") from err
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (OSError, TimeoutError) as err:
        client.close()
        raise ClusterError(f"the Dask scheduler at {spec!r} has no worker (none joined in {timeout:g} s)") from err
    return ClusterHandle(client, spec)


def _check_handshake(spec: str, timeout: float) -> None:
    """For a TCP address: refuses (ClusterError) a server that does not open with Dask's handshake, whose
    first 8 bytes are the little-endian length of a small message. Something else there (an HTTP server
    waits for a request) would make Dask's client hang or read a length of exabytes."""
    scheme, _, rest = spec.rpartition("://")
    if scheme not in ("", "tcp"):
        return
    host, _, port = rest.rpartition(":")
    if not port.isdigit():
        return
    with socket.create_connection((host.strip("[]") or "127.0.0.1", int(port)), timeout=timeout) as sock:
        sock.settimeout(timeout)
        head = b""
        try:
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    break
                head += chunk
        except TimeoutError:
            pass
    if len(head) < 8 or int.from_bytes(head, "little") > MAX_HANDSHAKE_BYTES:
        raise ClusterError(f"the address {spec!r} answers, but not as a Dask scheduler (no Dask handshake)")


def _one_line(err: BaseException) -> str:
    """An exception as one line."""
    return " ".join(f"{type(err).__name__}: {err}".split())


def _probe(dask_worker=None) -> dict:
    """Runs on a worker (Client.run): its process, machine, commit, backends, resources and pinned card."""
    info = machine_info()
    return {
        "name": str(dask_worker.name),
        "pid": os.getpid(),
        "hostname": info["hostname"],
        "machine_id": info["machine_id"],
        "commit": commit_info()["commit"],
        "engine_threads": info["engine_threads"],
        "cpu_count": info["cpu_count"],
        "backends": tuple(b for b in info["backends"].split(",") if b),
        "resources": dict(dask_worker.state.total_resources),
        "gpu_device": os.environ.get("CUDA_VISIBLE_DEVICES"),
    }


def survey(client) -> list[WorkerInfo]:
    """Every worker of the cluster, as it reports itself."""
    workers = [WorkerInfo(address=addr, **info) for addr, info in client.run(_probe).items()]
    return sorted(workers, key=lambda w: (w.hostname, w.name))


def check_workers(workers: list[WorkerInfo], commit: str, backends: list[str]) -> dict:
    """Refuses (ClusterError) workers at another commit, GPU workers without the cuda backend or sharing a card,
    and backends no worker can take; returns {hostname: number of workers there holding CPU}."""
    for w in workers:
        if w.commit != commit:
            raise ClusterError(
                f"worker {w.name} on {w.hostname} runs commit {w.commit[:10]}, this checkout is "
                f"{commit[:10]}: install the same commit on every worker"
            )
    cards: dict = {}
    for w in workers:
        if not w.resources.get("GPU"):
            continue
        if "cuda" not in w.backends:
            raise ClusterError(f"worker {w.name} on {w.hostname} offers a GPU but its engine has no cuda backend")
        if not w.gpu_device or "," in w.gpu_device:
            raise ClusterError(
                f"worker {w.name} on {w.hostname} offers a GPU but is not pinned to one card: "
                "start it with CUDA_VISIBLE_DEVICES=<one card>"
            )
        other = cards.setdefault((w.hostname, w.gpu_device), w.name)
        if other != w.name:
            raise ClusterError(
                f"workers {other} and {w.name} on {w.hostname} share GPU {w.gpu_device}: one worker per card"
            )
    for backend in backends:
        resource = BACKEND_RESOURCE[backend]
        if not any(w.resources.get(resource) and backend in w.backends for w in workers):
            raise ClusterError(
                f"no worker offers the resource {resource} for the {backend} backend "
                f"(start one with: dask worker ADDRESS --nthreads 1 --resources {resource}=1)"
            )
    hosts: dict = {}
    for w in workers:
        hosts[w.hostname] = hosts.get(w.hostname, 0) + (1 if w.resources.get("CPU") else 0)
    return hosts


def plan(todo: list[Configuration], slots: dict, gallery_limit: int, error_limit: int) -> ClusterPlan:
    """Cuts `todo` (suite order) into tasks: per (volume, backend, brick size), whole consecutive views until a
    task holds 1 / (TASKS_PER_SLOT * slots[backend]) of the group's configurations (or MAX_VIEWS_PER_TASK views);
    and notes, per scene, the first rotations that a serial run would give a gallery render and a
    reference-error check, so tasks pick the same ones."""
    out = ClusterPlan()
    for c in todo:
        for table, scene, limit in (
            (out.gallery_views, gallery_scene(c), gallery_limit),
            (out.error_views, error_scene(c), error_limit),
        ):
            rotations = table.setdefault(scene, [])
            if c.rotation not in rotations and len(rotations) < limit:
                rotations.append(c.rotation)
    for (_, backend, _), group in _group(todo, lambda c: (c.volume_key, c.backend, c.brick_size)).items():
        target = -(-len(group) // (TASKS_PER_SLOT * max(1, slots.get(backend, 1))))
        task, views = [], 0
        for view in _group(group, lambda c: c.view_key).values():
            task.extend(view)
            views += 1
            if len(task) >= target or views == MAX_VIEWS_PER_TASK:
                out.tasks.append(task)
                task, views = [], 0
        if task:
            out.tasks.append(task)
    return out


def prepare_volumes(todo: list[Configuration], log=print) -> None:
    """Generates the volumes of `todo` into this host's dataset cache before the tasks start, so that local
    workers read them instead of generating one volume N times at once, beside other workers' timings. A volume
    that cannot be made is left to its tasks, which record the reason in error rows."""
    for dataset, size, dtype, seed in OrderedDict.fromkeys(c.volume_key for c in todo):
        started = time.perf_counter()
        try:
            cache.get_or_generate(dataset, size, dtype, seed)
        except Exception as err:
            log(f"volume {dataset} {size}^3 not prepared ({_one_line(err)}); its tasks will record the error")
            continue
        log(f"volume {dataset} {size}^3 {dtype} (seed {seed}) in the cache after {time.perf_counter() - started:.1f} s")


class _TaskRows:
    """The sink of a task's runner: keeps the rows and posts a progress event per finished configuration."""

    def __init__(self, worker, run_id: str):
        self.worker, self.run_id, self.rows = worker, run_id, []

    def add(self, rows: list[dict]) -> None:
        """Keeps rows and tells the driver which configurations they finish."""
        self.rows.extend(rows)
        keys = list(OrderedDict.fromkeys(r["config_key"] for r in rows))
        self.worker.log_event(
            PROGRESS_TOPIC,
            {"run_id": self.run_id, "config_keys": keys, "worker": str(self.worker.name), "pid": os.getpid()},
        )

    def flush(self) -> None:
        """Nothing to do: the rows travel back with the task's result."""


def measure_task(
    suite: Suite,
    configs: list[Configuration],
    run_id: str,
    commit: dict,
    cpu_workers: dict,
    gallery_views: dict,
    error_views: dict,
) -> dict:
    """Runs on a worker: measures `configs` with the serial runner into a scratch directory; returns the rows
    (with this worker's machine info), the files written there as {relative path: bytes} and the counts."""
    # distributed is imported only on the cluster path: the serial runner neither pays for it nor needs it
    from distributed import get_worker

    worker = get_worker()
    scratch = Path(tempfile.mkdtemp(prefix="bvhbench-task-"))
    try:
        runner = Runner(suite, scratch, progress=False, log=lambda *_: None)
        info = machine_info()
        runner.machine = {
            **info,
            "cluster_worker": str(worker.name),
            "gpu_device": os.environ.get("CUDA_VISIBLE_DEVICES") or "",
            "cpu_workers_on_host": int(cpu_workers.get(info["hostname"], 0)),
        }
        runner.commit = commit
        for c in configs:
            runner.gallery_counts.setdefault(gallery_scene(c), set(gallery_views.get(gallery_scene(c), ())))
            runner.error_views.setdefault(error_scene(c), list(error_views.get(error_scene(c), ())))
        summary = RunSummary(run_id=run_id)
        sink = _TaskRows(worker, run_id)
        runner.measure(configs, sink, None, summary)
        files = {str(p.relative_to(scratch)): p.read_bytes() for p in sorted(scratch.rglob("*")) if p.is_file()}
        return {
            "rows": sink.rows,
            "files": files,
            "measured": summary.measured,
            "failed": summary.failed,
            "errors": summary.errors,
            "unavailable": summary.unavailable,
            "unavailable_reasons": summary.unavailable_reasons,
            "worker": str(worker.name),
        }
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _write_file(path: Path, data: bytes) -> None:
    """Writes a task's file into the report directory (atomically), keeping one already there."""
    if path.exists():
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    temp.write_bytes(data)
    os.replace(temp, path)


class _Progress:
    """Configurations done/total across the cluster: a tqdm bar, or a log line per finished task."""

    def __init__(self, run_id: str, total: int, name: str, progress: bool, log, on_event=None):
        self.run_id, self.total, self.done, self.log, self.on_event = run_id, total, set(), log, on_event
        self.lock = threading.Lock()
        self.bar = None
        if progress:
            self.bar = tqdm(total=total, unit="config", desc=f"{name} (cluster)", dynamic_ncols=True)

    def event(self, event) -> None:
        """A worker's progress event (timestamp, message) of this run: counts its configurations once each."""
        _, message = event
        if message.get("run_id") != self.run_id:
            return
        self.count(message["config_keys"])
        if self.on_event is not None:
            self.on_event(message)

    def count(self, keys) -> int:
        """Marks configurations done; returns how many were new."""
        with self.lock:
            new = set(keys) - self.done
            self.done |= new
            if self.bar is not None and new:
                self.bar.update(len(new))
        return len(new)

    def task_done(self, keys, worker: str) -> None:
        """A task's result arrived: counts any configuration whose event has not come yet, logs without a bar."""
        self.count(keys)
        if self.bar is None:
            self.log(f"{len(self.done)}/{self.total} configurations done (task of {len(keys)} on worker {worker})")

    def close(self) -> None:
        """Closes the bar."""
        if self.bar is not None:
            self.bar.close()


def run_on_cluster(
    suite: Suite,
    out_dir,
    handle: ClusterHandle,
    stride: int = 1,
    force: bool = False,
    progress: bool = True,
    log=print,
    backends: list[str] | None = None,
    on_event=None,
) -> RunSummary:
    """Measures `suite` on the cluster into the results store at `out_dir` (this process writes every row);
    `on_event(message)` sees each worker progress event. Raises ClusterError for an unusable cluster."""
    # distributed is imported only on the cluster path: the serial runner neither pays for it nor needs it
    from distributed import as_completed

    out_dir = Path(out_dir)
    client = handle.client
    summary = RunSummary(run_id=new_run_id())
    commit = commit_info()
    workers = survey(client)
    for w in workers:
        log(
            f"worker {w.name} pid {w.pid} on {w.hostname} (machine {w.machine_id}): resources "
            f"{w.resources or 'none'}, CUDA_VISIBLE_DEVICES={w.gpu_device!r}"
        )
    if backends is None:
        backends = sorted({b for w in workers for b in w.backends if w.resources.get(BACKEND_RESOURCE.get(b))})
        if not backends:
            raise ClusterError(
                f"no worker of {handle.spec} offers the resource GPU or CPU (see README: dask worker --resources)"
            )
    configs = suite.configurations(stride, backends)
    summary.planned = len(configs)
    if not configs:
        return summary
    cpu_workers = check_workers(workers, commit["commit"], sorted({c.backend for c in configs}))
    for w in workers:
        if w.resources.get("CPU") and w.engine_threads == 1 < w.cpu_count:
            log(
                f"worker {w.name} on {w.hostname} runs the cpu engine on 1 of {w.cpu_count} cores (OMP_NUM_THREADS=1, "
                "Dask's nanny default): start it with OMP_NUM_THREADS set to the cores it may use"
            )
    shared = {h: n for h, n in cpu_workers.items() if n > 1}
    if shared and "cpu" in backends:
        log(
            f"cpu timings on {', '.join(f'{h} ({n} workers)' for h, n in shared.items())} share the host's CPU: "
            "they disturb each other and are marked in the store (cpu_workers_on_host) and the report"
        )
    runner = Runner(suite, out_dir, stride, force, progress=False, log=log, backends=backends)
    store = runner.store
    store.remove_temporaries()
    done = set()
    if not force:
        for machine_id in sorted({w.machine_id for w in workers}):
            done |= store.measured_keys(commit["commit"], machine_id)
    todo = [c for c in configs if c.key not in done]
    summary.skipped = len(configs) - len(todo)
    if summary.skipped:
        log(
            f"skipping {summary.skipped} configurations already measured at commit {commit['commit'][:10]} on "
            "the cluster's machines (use --force to measure again)"
        )
    slots = {b: sum(1 for w in workers if w.resources.get(BACKEND_RESOURCE[b]) and b in w.backends) for b in backends}
    if handle.local is not None:
        prepare_volumes(todo, log)
    work = plan(todo, slots, runner.gallery_views, int(runner.accuracy.get("views", 1)))
    bar = _Progress(summary.run_id, len(todo), suite.name, progress, log, on_event)
    client.subscribe_topic(PROGRESS_TOPIC, bar.event)
    flusher, stored = _Flusher(store), set()
    futures = {}
    try:
        for configs_of_task in work.tasks:
            scenes_g = {gallery_scene(c) for c in configs_of_task}
            scenes_e = {error_scene(c) for c in configs_of_task}
            future = client.submit(
                measure_task,
                suite,
                configs_of_task,
                summary.run_id,
                commit,
                cpu_workers,
                {s: work.gallery_views[s] for s in scenes_g},
                {s: work.error_views[s] for s in scenes_e},
                resources={BACKEND_RESOURCE[configs_of_task[0].backend]: 1},
                pure=False,
                key=f"bvhbench-{summary.run_id}-{len(futures)}",
            )
            futures[future] = configs_of_task
        for future in as_completed(list(futures)):
            configs_of_task = futures.pop(future)
            try:
                result = future.result()
            except Exception as err:
                message = f"task lost ({_one_line(err)}); nothing of it is stored, run again to resume"
                summary.failed += len(configs_of_task)
                summary.errors.extend((c.label, message) for c in configs_of_task)
                bar.task_done([c.key for c in configs_of_task], "-")
                continue
            finally:
                future.release()
            for rel, data in result["files"].items():
                _write_file(out_dir / rel, data)
            rows = [r for r in result["rows"] if r["config_key"] not in stored]
            stored |= {r["config_key"] for r in rows}
            flusher.add(rows)
            summary.measured += result["measured"]
            summary.failed += result["failed"]
            summary.errors.extend(result["errors"])
            summary.unavailable += result["unavailable"]
            summary.unavailable_reasons.extend(result["unavailable_reasons"])
            bar.task_done([c.key for c in configs_of_task], result["worker"])
    except KeyboardInterrupt:
        summary.interrupted = True
        client.cancel(list(futures))
    finally:
        client.unsubscribe_topic(PROGRESS_TOPIC)
        flusher.flush()
        bar.close()
    summary.rows = flusher.written
    if not summary.interrupted:
        store.compact()
    return summary


def run_suite_on_cluster(
    suite: Suite, out_dir, spec: str, cpu_workers_per_host: int = 1, timeout: float = CONNECT_TIMEOUT_S, **options
) -> RunSummary:
    """Connects to (or starts) the cluster `spec`, measures `suite` into `out_dir` on it, and disconnects;
    `options` are run_on_cluster's (stride, force, progress, log, backends, on_event)."""
    handle = connect(spec, cpu_workers_per_host, timeout, log=options.get("log", print))
    try:
        return run_on_cluster(suite, out_dir, handle, **options)
    finally:
        handle.close()
