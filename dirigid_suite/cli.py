"""The ``dirigid`` command line: list, run, compare, bench, reproduce.

The work is done in :mod:`dirigid_suite.rollout` and :mod:`dirigid_suite.experiments`; this module
only parses arguments and reports bad ones as usage errors naming what is valid.
"""

from __future__ import annotations

import argparse
import ast
import sys
import time

import numpy as np

from dirigid_suite import experiments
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


def _csv(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def _seeds(text: str) -> list[int]:
    try:
        return [int(x) for x in _csv(text)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds expects integers separated by commas, got {text!r}") from None


def _cmd_list(args, parser) -> int:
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


def _check_names(parser, tasks=(), ctrls=()) -> None:
    try:
        for t in tasks:
            experiments.split_task(t)
        experiments.check_controllers(ctrls)
    except ValueError as exc:
        parser.error(str(exc))


def _cmd_compare(args, parser) -> int:
    ctrls = _csv(args.controllers)
    tasks = _csv(args.tasks) if args.tasks else list(experiments.task_ids("control"))
    if not ctrls:
        parser.error("--controllers needs at least one name")
    _check_names(parser, tasks, ctrls)
    rows = experiments.compare(ctrls, tasks, args.seeds, steps=args.steps, workers=args.workers, out=args.out,
                               record=args.record, resume=args.resume, gripper=args.gripper)
    metrics = ("steps", "final_task_error", "max_stretch_ratio", "max_penetration", "mean_solve_time_ms")
    print(experiments.markdown_table(experiments.summarise(rows, metrics), ("task", "controller", "episodes",
                                                                            *metrics)))
    print(f"results: {args.out}/results.csv; plots: {args.out}/final_task_error.png, "
          f"{args.out}/max_stretch_ratio.png")
    return 1 if any(r.get("error") for r in rows) else 0


def _cmd_bench(args, parser) -> int:
    tasks = _csv(args.tasks) if args.tasks else list(experiments.task_ids())
    _check_names(parser, tasks)
    rows = experiments.bench(tasks, steps=args.steps, seed=args.seed)
    print(experiments.markdown_table(rows, ("task", "points", "steps", "reset_s", "step_ms", "steps_per_s",
                                            "realtime_factor"), fmt=".3g"))
    print("(zero controller; step = controller + simulation + observations; real-time factor = dt / step)")
    return 0


def _cmd_reproduce(args, parser) -> int:
    tasks = _csv(args.tasks) if args.tasks else None
    _check_names(parser, tasks or ())
    report, failed = experiments.reproduce(args.out, quick=args.quick, steps=args.steps, workers=args.workers,
                                           seed=args.seed, tasks=tasks)
    print(f"report: {report}")
    for f in failed:
        print(f"failed: {f}", file=sys.stderr)
    return 1 if failed else 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dirigid", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list tasks and controllers")
    p.set_defaults(handler=_cmd_list, parser=p)

    p = sub.add_parser("run", help="run one episode and print its metrics")
    p.add_argument("domain")
    p.add_argument("task")
    p.add_argument("--controller", default="zero")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="controller option (repeatable)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=None, help="control steps (default: the task's limit)")
    p.add_argument("--gripper", choices=("floating", "iiwa"), default="floating")
    p.add_argument("--rrd", default=None, help="write a Rerun recording to this path")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=_cmd_run, parser=p)

    p = sub.add_parser("compare", help="controllers x tasks x seeds episodes: a CSV, a table and plots")
    p.add_argument("--controllers", required=True, help="comma-separated controller names")
    p.add_argument("--tasks", default=None, help="comma-separated domain.task ids (default: the control tasks)")
    p.add_argument("--seeds", type=_seeds, default=[0], help="comma-separated seeds (default: 0)")
    p.add_argument("--steps", type=int, default=None, help="at most this many steps per episode")
    p.add_argument("--workers", type=int, default=1, help="worker processes")
    p.add_argument("--out", default="compare", help="output folder (results.csv, plots)")
    p.add_argument("--gripper", choices=("floating", "iiwa"), default="floating")
    p.add_argument("--record", action="store_true", help="also write a Rerun recording per episode")
    p.add_argument("--resume", action="store_true", help="keep OUT/results.csv and skip the episodes in it")
    p.set_defaults(handler=_cmd_compare, parser=p)

    p = sub.add_parser("bench", help="simulation speed of each task (zero controller)")
    p.add_argument("--tasks", default=None, help="comma-separated domain.task ids (default: all)")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(handler=_cmd_bench, parser=p)

    p = sub.add_parser("reproduce", help="the paper's experiments into OUT/REPORT.md")
    p.add_argument("--out", default="reproduce")
    p.add_argument("--quick", action="store_true", help="a smoke test: the controller experiments run a few "
                   "steps each (under a minute instead of the full run)")
    p.add_argument("--steps", type=int, default=None, help="at most this many steps in the model-accuracy "
                   "episodes (and in a --tasks comparison); the paper's controller experiments then run "
                   "shortened, as with --quick")
    p.add_argument("--workers", type=int, default=1, help="worker processes for the controller episodes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tasks", default=None, help="comma-separated domain.task ids to restrict the run to")
    p.set_defaults(handler=_cmd_reproduce, parser=p)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    np.set_printoptions(precision=4, suppress=True)
    if getattr(args, "steps", None) is not None and args.steps < 1:
        args.parser.error("--steps must be at least 1")
    if getattr(args, "workers", 1) < 1:
        args.parser.error("--workers must be at least 1")
    return args.handler(args, args.parser)


if __name__ == "__main__":
    sys.exit(main())
