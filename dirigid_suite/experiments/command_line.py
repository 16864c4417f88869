"""The pieces of a command line shared by ``dirigid`` (:mod:`dirigid_suite.cli`) and the ``tools/``
scripts: argument types, the options every script has, and how a script ends."""

from __future__ import annotations

import argparse

from dirigid_suite.experiments import progress
from dirigid_suite.experiments.paper_common import PAPER_QUICK_STEPS


def int_at_least(low: int):
    """An ``argparse`` type: an integer >= ``low`` (a usage error naming the bound otherwise)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {value}")
        return value

    return parse


positive_int = int_at_least(1)


def tool_parser(doc: str, seed: bool = True, out_default: str | None = None) -> argparse.ArgumentParser:
    """The command line every ``tools/`` script starts from: ``--out`` (required unless
    ``out_default``), ``--seed`` (with ``seed``) and ``--quiet``, ``doc`` as its help."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=out_default is None, default=out_default, help="output folder (created)")
    if seed:
        parser.add_argument("--seed", type=int_at_least(0), default=0)
    parser.add_argument("--quiet", action="store_true", help="no progress bars (drawn only on a terminal)")
    return parser


def run_tool(args, call, table, written: str) -> int:
    """The end of every ``tools/`` script: ``call()`` (progress shown unless ``args.quiet``), then
    ``table(its result)`` and what was ``written`` printed; exit status 0."""
    with progress.quiet(args.quiet):
        data = call()
    print(table(data))
    print(f"wrote {written}")
    return 0


def experiment_main(argv, doc: str, run, table, written: str) -> int:
    """The command line of the paper's experiment scripts in ``tools/``: ``--out DIR [--seed S]
    [--quick] [--quiet]``, ``run(out, quick=, seed=)``, its ``table`` and what was ``written``."""
    parser = tool_parser(doc)
    parser.add_argument("--quick", action="store_true", help=f"{PAPER_QUICK_STEPS} steps per run (a smoke test)")
    args = parser.parse_args(argv)
    return run_tool(args, lambda: run(args.out, quick=args.quick, seed=args.seed), table, f"{written} in {args.out}")
