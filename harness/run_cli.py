"""`bvhbench run`, `bvhbench report` and `bvhbench compare`: measure a suite and write its report, re-write a
report from stored results, and judge the configurations of two result sets against their naive controls."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from tqdm import tqdm

import engine
from harness.cli_types import backend_problem, float_between, int_at_least
from harness.report.writer import write_report
from harness.run.cluster import ClusterError, run_suite_on_cluster
from harness.run.compare import DEFAULT_ALPHA, DEFAULT_FACTOR, SLOWER, compare_paths
from harness.run.output_dir import check_output_dir, write_failure
from harness.run.results_store import ResultsStore
from harness.run.runner import run_suite
from harness.run.suite import load_suite

DEFAULT_OUT = Path("reports/latest")


def register(subparsers) -> None:
    """Adds the `run`, `report` and `compare` subcommands."""
    p = subparsers.add_parser("run", help="measure a benchmark suite and write its report (HTML + Markdown)")
    p.add_argument("--suite", default="quick", help="suite name (quick, paper, tiny) or a TOML file (default quick)")
    p.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        help=f"report and results directory (default {DEFAULT_OUT}); runs into one directory append",
    )
    p.add_argument(
        "--stride", type=int_at_least(1), default=1, help="keep every N-th rotation of each group (default 1: all)"
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="measure again configurations already measured for this commit on this machine",
    )
    p.add_argument(
        "--backend",
        action="append",
        dest="backends",
        choices=engine.BACKENDS,
        help="restrict to these backends (repeatable; default: every available backend)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--cluster",
        metavar="local:N|ADDRESS",
        help="measure on a Dask distributed cluster: local:N starts N worker processes here (one per "
        "GPU), an address (tcp://host:8786) joins a running scheduler; see README",
    )
    p.add_argument(
        "--cpu-workers-per-host",
        type=int_at_least(1),
        default=1,
        metavar="K",
        help="with --cluster local:N: workers allowed to time cpu configurations at once (default 1; "
        "rows measured with more are marked)",
    )
    p.add_argument(
        "--cluster-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="with --cluster ADDRESS: seconds to wait for the scheduler and its first worker, in (0, 86400] "
        "(default 10)",
    )
    p.set_defaults(func=run_command)

    p = subparsers.add_parser("report", help="write the report of stored results")
    p.add_argument("results", type=Path, help="results directory (with results.parquet) or a .parquet file")
    p.add_argument("--out", type=Path, help="report directory (default: the results directory)")
    p.add_argument(
        "--accuracy-sweep",
        type=Path,
        help="JSON rows of harness.accuracy.error_sweep to draw in the run-time-against-error section "
        "(default: the file the previous report in --out used)",
    )
    p.add_argument(
        "--stability",
        type=Path,
        help="the stress suite's stability-table JSON to include (default: the file the previous report in --out used)",
    )
    p.set_defaults(func=report_command)

    p = subparsers.add_parser(
        "compare",
        help="judge each configuration of B against A, against its scene's naive control: SAME, FASTER, SLOWER",
        description="Judge each configuration measured in both A and B on its time against its scene's naive "
        "control measured in the same round of the same run (the machine's drift between the runs is printed on "
        "its own line). FASTER/SLOWER need both a ratio B/A of the medians of those ratios past --factor and a "
        'significant two-sided Mann-Whitney U test on them (p < --alpha); "can\'t tell (n=...)" where their '
        'number cannot reach p < --alpha; else SAME. The work counters are compared exactly: "same work" '
        'or "work changed" with the counters that moved. Rows are sorted by that ratio, largest first.',
    )
    p.add_argument("a", help="baseline results (directory or .parquet)")
    p.add_argument("b", help="results to compare (directory or .parquet)")
    p.add_argument(
        "--metric",
        default="frame_ms",
        choices=("frame_ms", "build_ms", "render_ms"),
        help="timing to compare (default frame_ms: build + render)",
    )
    p.add_argument(
        "--factor",
        type=float_between(1.0, float("inf")),
        default=DEFAULT_FACTOR,
        help=f"smallest ratio of medians that counts as a change (default {DEFAULT_FACTOR:g}, as asv -f)",
    )
    p.add_argument(
        "--alpha",
        type=float_between(0.0, 1.0),
        default=DEFAULT_ALPHA,
        help=f"significance level of the Mann-Whitney U test (default {DEFAULT_ALPHA:g})",
    )
    p.add_argument(
        "--fail-on-regression",
        action="store_true",
        help="exit with status 1 when any configuration is SLOWER against its control (for CI)",
    )
    p.add_argument("--csv", type=Path, help="also write the comparison table as CSV")
    p.set_defaults(func=compare_command)


def run_command(args) -> int:
    """Runs the suite into --out, then writes the report; exit 1 if a configuration failed, 130 if interrupted."""
    problem = backend_problem(args.backends)
    if problem:
        print(f"bvhbench run: {problem}", file=sys.stderr)
        return 2
    if args.stride < 1:
        print(f"bvhbench run: --stride must be a positive integer, got {args.stride}", file=sys.stderr)
        return 2
    try:
        suite = load_suite(args.suite)
        check_output_dir(args.out)
    except (FileNotFoundError, ValueError) as err:
        print(f"bvhbench run: {err}", file=sys.stderr)
        return 2
    log = print
    if not args.no_progress:
        log = tqdm.write
    started = time.perf_counter()
    print(f"suite {suite.name}: {suite.description}")
    try:
        if args.cluster:
            try:
                summary = run_suite_on_cluster(
                    suite,
                    args.out,
                    args.cluster,
                    args.cpu_workers_per_host,
                    timeout=args.cluster_timeout,
                    stride=args.stride,
                    force=args.force,
                    progress=not args.no_progress,
                    log=log,
                    backends=args.backends,
                )
            except ClusterError as err:
                print(f"bvhbench run: {err}", file=sys.stderr)
                return 2
        else:
            summary = run_suite(
                suite,
                args.out,
                stride=args.stride,
                force=args.force,
                progress=not args.no_progress,
                log=log,
                backends=args.backends,
            )
    except (FileNotFoundError, ValueError) as err:  # e.g. a corrupt results store under --out
        print(f"bvhbench run: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # a full disk or a file system gone read-only mid-run
        print(f"bvhbench run: {write_failure(err, args.out)}", file=sys.stderr)
        return 2
    elapsed = time.perf_counter() - started
    if summary.planned == 0:
        print(
            f"bvhbench run: suite {suite.name} has no configuration for the backends available here "
            f"({', '.join(args.backends or engine.available_backends())}); its backend axis names others",
            file=sys.stderr,
        )
        return 2
    unavailable = f", {summary.unavailable} not available here" if summary.unavailable else ""
    print(
        f"run {summary.run_id}: {summary.measured} measured, {summary.skipped} skipped (already measured), "
        f"{summary.failed} failed{unavailable}, {summary.rows} rows in {elapsed / 60:.1f} min -> {args.out}"
    )
    for label, message in summary.errors[:20]:
        print(f"  failed: {label}: {message}", file=sys.stderr)
    for reason in sorted({message for _, message in summary.unavailable_reasons}):
        labels = [label for label, message in summary.unavailable_reasons if message == reason]
        print(f"  not available here ({len(labels)} configurations, not a failure): {reason}", file=sys.stderr)
    if summary.interrupted:
        print(
            "interrupted: the finished configurations are stored; run the same command again to resume", file=sys.stderr
        )
        return 130
    if not ResultsStore(args.out).exists():
        print("bvhbench run: no results to report (no configuration ran)", file=sys.stderr)
        return 1
    sweep, stability = suite.report.get("accuracy_sweep"), suite.report.get("stability")
    try:
        paths = write_report(
            args.out,
            args.out,
            accuracy_sweep=Path(sweep) if sweep else None,
            stability=Path(stability) if stability else None,
        )
    except OSError as err:
        print(f"bvhbench run: {write_failure(err, args.out)}", file=sys.stderr)
        return 2
    print(f"report: {paths.html} and {paths.markdown}")
    return 1 if summary.failed else 0


def report_command(args) -> int:
    """Writes index.html and report.md for stored results."""
    out = args.out or (args.results if args.results.is_dir() else args.results.parent)
    try:
        check_output_dir(out)
        paths = write_report(args.results, out, accuracy_sweep=args.accuracy_sweep, stability=args.stability)
    except (FileNotFoundError, ValueError) as err:
        print(f"bvhbench report: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"bvhbench report: cannot write the report in {out}: {err.strerror or err}", file=sys.stderr)
        return 2
    print(f"report: {paths.html} and {paths.markdown}")
    return 0


def compare_command(args) -> int:
    """Prints the comparison of B against A; with --fail-on-regression exit 1 if any configuration is SLOWER
    against its scene's control."""
    try:
        table, text = compare_paths(args.a, args.b, args.metric, args.factor, args.alpha)
    except (FileNotFoundError, ValueError) as err:
        print(f"bvhbench compare: {err}", file=sys.stderr)
        return 2
    print(text)
    if args.csv:
        table.to_csv(args.csv, index=False)
        print(f"wrote {args.csv}")
    slower = int((table["label"] == SLOWER).sum()) if not table.empty else 0
    if args.fail_on_regression and slower:
        print(f"bvhbench compare: {slower} configuration(s) SLOWER (--fail-on-regression)", file=sys.stderr)
        return 1
    return 0
