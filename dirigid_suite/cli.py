"""The ``dirigid`` command line: list tasks and controllers, run an episode."""

from __future__ import annotations

import argparse
import ast
import sys
import time

import numpy as np

from dirigid_suite.rollout import run_episode


def _parse_set(items: list[str]) -> dict:
    """``["s_s=0.6", "name=abc"]`` -> ``{"s_s": 0.6, "name": "abc"}`` (Python literals where possible)."""
    out = {}
    for item in items:
        if "=" not in item:
            raise argparse.ArgumentTypeError(f"--set expects key=value, got {item!r}")
        key, value = item.split("=", 1)
        try:
            out[key.strip()] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key.strip()] = value
    return out


def _cmd_list(args) -> int:
    import controllers
    import dirigid_suite

    print("tasks:")
    for domain, task in dirigid_suite.ALL_TASKS:
        print(f"  {domain} {task}")
    print("controllers:")
    for name in controllers.available():
        print(f"  {name}")
    return 0


def _progress(step: int, total: int, started: float, stream=sys.stderr) -> None:
    width = 30
    done = int(width * step / max(total, 1))
    rate = step / max(time.perf_counter() - started, 1e-9)
    stream.write(f"\r[{'#' * done}{'.' * (width - done)}] {step}/{total} steps  {rate:6.1f} steps/s")
    stream.flush()


def _cmd_run(args, parser) -> int:
    import controllers
    import dirigid_suite

    if (args.domain, args.task) not in dirigid_suite.ALL_TASKS:
        parser.error(
            f"unknown task {args.domain} {args.task}; valid: "
            + ", ".join(f"{d} {t}" for d, t in dirigid_suite.ALL_TASKS)
        )
    if args.controller not in controllers.available():
        parser.error(f"unknown controller {args.controller!r}; valid: {', '.join(controllers.available())}")
    try:
        overrides = _parse_set(args.set or [])
        ctrl = controllers.make(args.controller, **overrides)
    except (ValueError, argparse.ArgumentTypeError) as exc:
        parser.error(str(exc))
    task_kwargs = {"random": args.seed, "gripper": args.gripper}
    env = dirigid_suite.load(args.domain, args.task, task_kwargs=task_kwargs)
    steps = args.steps if args.steps is not None else env.task.time_limit_steps
    started = time.perf_counter()
    show = not args.quiet and sys.stderr.isatty()
    result = run_episode(
        env, ctrl, steps=steps, rrd_path=args.rrd, seed=args.seed,
        on_step=(lambda k: _progress(k, steps, started)) if show else None,
    )
    if show:
        sys.stderr.write("\n")
    print(result.summary_table())
    if args.rrd:
        print(f"recording: {args.rrd}  (open with: rerun {args.rrd})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dirigid", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list tasks and controllers")
    run = sub.add_parser("run", help="run one episode and print its metrics")
    run.add_argument("domain")
    run.add_argument("task")
    run.add_argument("--controller", default="zero")
    run.add_argument("--set", action="append", metavar="KEY=VALUE", help="controller option (repeatable)")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--steps", type=int, default=None, help="control steps (default: the task's limit)")
    run.add_argument("--gripper", choices=("floating", "iiwa"), default="floating")
    run.add_argument("--rrd", default=None, help="write a Rerun recording to this path")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    np.set_printoptions(precision=4, suppress=True)
    if args.command == "list":
        return _cmd_list(args)
    if args.command == "run":
        return _cmd_run(args, parser)
    parser.error(f"unknown command {args.command!r}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
