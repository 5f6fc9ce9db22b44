"""Where a number came from: the commit and machine of the accuracy study's files, and how far a commit lies
behind another in this checkout's history (so a section can say its numbers are older than the run).
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Sequence
from pathlib import Path

from harness.report.formatting import fmt

REPOSITORY = Path(__file__).resolve().parents[2]
# Code whose change changes what a suite measures (a report-only change is redone by `bvhbench report`).
MEASURED_CODE = ("engine", "baselines", "datasets_gen", "harness/run", "harness/accuracy", "harness/suites")


def _git(*args: str) -> str | None:
    """stdout of a git command in this repository, None when git or the commits are not there."""
    try:
        done = subprocess.run(["git", *args], cwd=REPOSITORY, capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def checkout_commit() -> str | None:
    """The commit this checkout is at."""
    return _git("rev-parse", "HEAD")


def commits_between(old: str, new: str) -> int | None:
    """How many commits `new` has that `old` lacks (None when either is not in this checkout's history)."""
    count = _git("rev-list", "--count", f"{old}..{new}")
    return int(count) if count is not None and count.isdigit() else None


def commits_touching(old: str, new: str, paths: Sequence[str] = MEASURED_CODE) -> list[str] | None:
    """'abc1234 subject' of each commit after `old` up to `new` that changed one of `paths` (None when the
    history lacks either commit)."""
    log = _git("log", "--format=%h %s", f"{old}..{new}", "--", *paths)
    return None if log is None else [line for line in log.splitlines() if line]


def study_meta(data_path: Path) -> dict | None:
    """The meta.json beside an accuracy-study file (None when missing or unreadable)."""
    try:
        return json.loads(Path(data_path).with_name("meta.json").read_text())
    except (OSError, ValueError):
        return None


def origin_of(data_path: Path) -> str:
    """Where an accuracy-study file came from, from the meta.json beside it (commit, machine, size, time)."""
    meta = study_meta(data_path)
    if meta is None:
        return "no meta.json beside it, so its commit and machine are not known."
    commit = str(meta.get("commit", "unknown"))[:10] + (" (dirty)" if meta.get("dirty") else "")
    machine = meta.get("machine", {})
    device = machine.get("cpu", {}).get("device") if isinstance(machine.get("cpu"), dict) else machine.get("cpu")
    return (
        f"commit {commit}, {machine.get('platform', 'unknown platform')}, {device or 'unknown device'}; "
        f"volumes {meta.get('datasets', '?')} at {meta.get('size', '?')}^3, images {meta.get('image', '?')} px, "
        f"{fmt(meta.get('seconds'))} s."
    )


def age_against_run(data_path: Path, run_commit: str | None, regenerate: str) -> str:
    """One sentence on whether a study file is from the run's commit: 'Not from this run: commit X is N
    commits before this run's Y; regenerate with ...', or that it is the run's commit."""
    meta = study_meta(data_path)
    study = str((meta or {}).get("commit") or "")
    if not study:
        return f"Not from this run: its commit is not recorded. Regenerate it with `{regenerate}`."
    dirty = " with uncommitted changes" if (meta or {}).get("dirty") else ""
    if run_commit and study == run_commit:
        return f"From this run's commit {study[:10]}{dirty}."
    behind = commits_between(study, run_commit) if run_commit else None
    where = (
        f"{behind} commits before this run's commit {run_commit[:10]}"
        if behind is not None
        else f"not an ancestor of this run's commit {str(run_commit)[:10]} in this checkout"
    )
    return f"Not from this run: measured at commit {study[:10]}{dirty}, {where}. Regenerate it with `{regenerate}`."
