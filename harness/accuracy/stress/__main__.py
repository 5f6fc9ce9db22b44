"""``python -m harness.accuracy.stress``: runs the stress suite, prints the stability table, writes JSON/Markdown."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from harness.accuracy.stress import run_suite, stability_markdown, write_stability_table


def main(argv=None) -> int:
    """``python -m harness.accuracy.stress``: runs the suite, prints the table, writes JSON/Markdown."""
    parser = argparse.ArgumentParser(prog="python -m harness.accuracy.stress", description=main.__doc__)
    parser.add_argument("--slow", action="store_true", help="also run the slow cases")
    parser.add_argument("--case", action="append", help="run only this case (repeatable)")
    parser.add_argument("--json", type=Path, help="write the table and details here")
    parser.add_argument("--md", type=Path, help="write the Markdown table here")
    args = parser.parse_args(argv)
    results = run_suite(include_slow=args.slow, names=args.case)
    if args.json:
        write_stability_table(results, args.json, args.md)
    elif args.md:
        args.md.parent.mkdir(parents=True, exist_ok=True)
        args.md.write_text(stability_markdown(results))
    print(stability_markdown(results))
    return 0 if all(r.passed for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
