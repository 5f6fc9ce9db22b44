"""The bvhbench command line: bad arguments are usage errors before any work, an unavailable backend is one clear
line and a non-zero exit, --version, a help text on every option, `datasets` sorted by size, a progress bar that
counts whole percent up to 100."""

from __future__ import annotations

import argparse

import pytest

import engine
from datasets_gen import cache
from harness import datasets_cli
from harness.cli import build_parser
from harness.cli import main as cli_main
from harness.datasets_cli import _ProgressBar

NO_CUDA = "cuda" not in engine.available_backends()


def _usage_error(argv, capsys) -> str:
    """Runs argv, expects argparse's exit status 2; returns stderr."""
    with pytest.raises(SystemExit) as exc:
        cli_main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["generate", "nbody", "--size", "0"], "must be at least 8, got 0"),
        (["generate", "nbody", "--size", "-5"], "must be at least 8, got -5"),
        (["generate", "aneurism", "--size", "16"], "aneurism volumes are at least 32^3"),
        (["generate", "nbody", "--size", "ten"], "expected an integer"),
        (["run", "--stride", "0"], "--stride: must be at least 1"),
        (["compare", "a", "b", "--alpha", "1.5"], "--alpha: must be in (0, 1)"),
        (["demo", "--size", "2"], "--size: must be at least 16"),
    ],
)
def test_bad_arguments_are_usage_errors_before_any_work(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("BVHBENCH_CACHE", str(tmp_path))
    err = _usage_error(argv, capsys)
    assert message in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing generated, no progress bar started


@pytest.mark.skipif(not NO_CUDA, reason="this machine has the CUDA backend")
@pytest.mark.parametrize("argv", [["run", "--backend", "cuda", "--no-progress"], ["demo", "--backend", "cuda"]])
def test_an_unavailable_backend_fails_up_front_with_one_line(argv, capsys, tmp_path):
    out = tmp_path / "out"
    assert cli_main([*argv, "--out", str(out / "x.png" if argv[0] == "demo" else out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "backend cuda is not available on this machine" in err
    assert not out.exists()


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        cli_main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("bvhbench ")


def test_every_option_of_every_command_has_a_help_text():
    parser = build_parser()
    assert "developer" not in parser.description.lower() and "Benchmark" in parser.description
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert all(choice.help for choice in sub._choices_actions)
    missing = [
        f"{name} {action.dest}"
        for name, command in sub.choices.items()
        for action in command._actions
        if not action.help and not isinstance(action, argparse._HelpAction)
    ]
    assert missing == []


def test_datasets_lists_sizes_numerically(tmp_path, capsys):
    for size in (100, 40):
        cache.get_or_generate("aneurism", size, "uint8", 0, directory=tmp_path)
    assert cli_main(["datasets", "--cache-dir", str(tmp_path)]) == 0
    sizes = [line.split()[1] for line in capsys.readouterr().out.splitlines() if line.startswith("aneurism")]
    assert sizes == ["40x40x40", "100x100x100"]


def test_datasets_says_why_a_large_volume_has_no_sparse_fraction(tmp_path, capsys, monkeypatch):
    cache.get_or_generate("nbody", 16, "uint8", 0, directory=tmp_path)
    monkeypatch.setattr(datasets_cli, "CHEAP_LISTING_BYTES", 0)  # every volume counts as large
    assert cli_main(["datasets", "--cache-dir", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert datasets_cli.NOT_COMPUTED in next(line for line in lines if line.startswith("nbody"))
    assert lines[-1].startswith(f"{datasets_cli.NOT_COMPUTED}: the sparse fraction is skipped for volumes over 0 MiB")


def test_progress_bar_counts_whole_percent_and_ends_at_100():
    bar = _ProgressBar("test")
    seen = []
    for fraction in (0.0, 1 / 3, 0.30, 0.6666, 0.999999):
        bar(fraction)
        seen.append(bar.bar.n)
    bar.close(finished=True)
    assert seen == [0, 33, 33, 66, 99] and bar.bar.n == 100
    assert all(isinstance(n, int) for n in seen)
