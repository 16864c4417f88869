"""The ``dirigid`` command line: list, run, compare, bench, reproduce.

The work is done in :mod:`dirigid_suite.rollout` and :mod:`dirigid_suite.experiments` (``compare``,
``sim_speed`` for ``bench``, ``reproduce``); this module only parses arguments, reports bad ones as
usage errors naming what is valid, and shows progress (:mod:`dirigid_suite.experiments.progress`).
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import pathlib
import sys

import numpy as np

from dirigid_suite.experiments import progress, ray_backend, sweeps
from dirigid_suite.experiments.command_line import int_at_least
from dirigid_suite.experiments.compare import (
    BACKENDS,
    check_controllers,
    check_results_file,
    compare,
    markdown_table,
    result_fields,
    split_task,
    summarise,
    task_ids,
)
from dirigid_suite.experiments.reproduce import reproduce
from dirigid_suite.experiments.sim_speed import bench
from dirigid_suite.rollout import run_episode


def _parse_set(items: list[str]) -> dict:
    """``["s_s=0.6", "name=abc"]`` -> ``{"s_s": 0.6, "name": "abc"}`` (Python literals where possible)."""
    out = {}
    for item in items:
        if "=" not in item:
            raise argparse.ArgumentTypeError(f"--set expects key=value, got {item!r}")
        key, value = item.split("=", 1)
        out[key.strip()] = sweeps.parse_value(value)  # the one rule, shared with --grid
    return out


def _writable_file(parser, path: str | None, option: str) -> None:
    """Fail now (before any expensive work) if ``path`` cannot be written."""
    if path is None:
        return
    folder = pathlib.Path(path).resolve().parent
    if not folder.is_dir():
        parser.error(f"{option} {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        parser.error(f"{option} {path}: the folder {folder} is not writable")
    # Permissions do not tell everything (/proc, a read-only mount): try, and leave no file behind.
    target = pathlib.Path(path)
    existed = target.exists()
    try:
        with target.open("ab"):
            pass
    except OSError as exc:
        parser.error(f"{option} {path}: cannot write it ({exc.strerror or exc})")
    if not existed:
        target.unlink()


def _writable_folder(parser, path: str, option: str) -> None:
    """Create ``path`` if needed; fail now if that is impossible or it is not writable."""
    try:
        pathlib.Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parser.error(f"{option} {path}: cannot create it ({exc.strerror or exc})")
    if not os.access(path, os.W_OK):
        parser.error(f"{option} {path}: not writable")


def _scripted_tasks() -> list[str]:
    """The registered tasks that have a scripted command (what ``--controller scripted`` replays)."""
    import dirigid_suite

    return [f"{d}.{t}" for d, t in dirigid_suite.ALL_TASKS if dirigid_suite.scene_spec(d, t).script]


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
    scripted = set(_scripted_tasks())
    for domain, task in dirigid_suite.ALL_TASKS:
        note = "  (has a scripted command: --controller scripted)" if f"{domain}.{task}" in scripted else ""
        print(f"  {domain} {task}{note}")
    print("controllers:")
    for name in controllers.available():
        print(f"  {name}")
    return 0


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
    if args.controller == "scripted" and not dirigid_suite.scene_spec(args.domain, args.task).script:
        parser.error(f"{args.domain}.{args.task} has no scripted command; tasks with one: "
                     + ", ".join(_scripted_tasks()))
    _writable_file(parser, args.rrd, "--rrd")
    try:
        overrides = _parse_set(args.set or [])
        ctrl = controllers.make(args.controller, **overrides)
    except (ValueError, TypeError, argparse.ArgumentTypeError) as exc:
        parser.error(str(exc))
    progress.note(f"building {args.domain}.{args.task} ({args.gripper}) and settling the object ...")
    task_kwargs = {"random": args.seed, "gripper": args.gripper}
    env = dirigid_suite.load(args.domain, args.task, task_kwargs=task_kwargs)
    steps = args.steps if args.steps is not None else env.task.time_limit_steps
    with progress.steps(steps, args.controller) as bar:
        try:
            if args.rrd:
                from dirigid_suite.recording import record_episode  # rerun: 0.3 s to import, only when recording

                result = record_episode(args.rrd, env, ctrl, steps=steps, seed=args.seed, observers=(bar,))
            else:
                result = run_episode(env, ctrl, steps=steps, seed=args.seed, observers=(bar,))
        except KeyboardInterrupt:
            bar.close()
            where = f"; the recording {args.rrd} is readable up to there" if args.rrd else ""
            print(f"interrupted after {bar.done} of {steps} steps{where}", file=sys.stderr)
            return 130
    print(result.summary_table())
    if args.rrd:
        print(f"recording: {args.rrd}  (open with: rerun {args.rrd})")
    return 0


def _check_names(parser, tasks=(), ctrls=()) -> None:
    try:
        for t in tasks:
            split_task(t)
        check_controllers(ctrls)
    except ValueError as exc:
        parser.error(str(exc))


def _json_object(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"--runtime-env expects a JSON object, got {text!r} ({exc})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"--runtime-env expects a JSON object, got {text!r}")
    return value


def _compare_grid(args, parser, ctrls: list[str]) -> dict:
    """``--grid`` as ``{controller: {option: values}}``, every combination checked now (a bad option
    or value is a usage error before any episode runs)."""
    try:
        grid = sweeps.grid_from_entries(args.grid or [])
    except ValueError as exc:
        parser.error(str(exc))
    _check_names(parser, ctrls=[*ctrls, *grid])
    try:
        result_fields(sweeps.option_names(sweeps.variants(ctrls, grid)))
    except (ValueError, TypeError) as exc:
        parser.error(f"--grid: {exc}")
    return grid


def _compare_backend(args, parser) -> None:
    """Usage errors of ``--backend`` and its options, Ray's absence included."""
    if args.backend != "ray":
        for option, value in (("--address", args.address), ("--runtime-env", args.runtime_env)):
            if value is not None:
                parser.error(f"{option} needs --backend ray")
    elif not ray_backend.available():
        parser.error(ray_backend.INSTALL_HINT)


def _cmd_compare(args, parser) -> int:
    ctrls = _csv(args.controllers) if args.controllers else []
    tasks = _csv(args.tasks) if args.tasks else list(task_ids("control"))
    if not ctrls and not args.grid:
        parser.error("--controllers or --grid needs at least one controller")
    _check_names(parser, tasks, ctrls)
    grid = _compare_grid(args, parser, ctrls)
    _compare_backend(args, parser)
    _writable_folder(parser, args.out, "--out")
    if args.resume:
        try:
            check_results_file(pathlib.Path(args.out) / "results.csv")
        except ValueError as exc:
            parser.error(str(exc))
    try:
        rows = compare(ctrls, tasks, args.seeds, steps=args.steps, workers=args.workers, out=args.out,
                       record=args.record, resume=args.resume, gripper=args.gripper, grid=grid,
                       backend=args.backend, address=args.address, runtime_env=args.runtime_env)
    except ray_backend.BackendError as exc:  # Ray could not be started or reached: nothing ran
        print(f"dirigid compare: {exc}", file=sys.stderr)
        return 1
    metrics = ("steps", "final_task_error", "max_stretch_ratio", "max_penetration", "mean_solve_time_ms")
    print(markdown_table(summarise(rows, metrics), ("task", "variant", "episodes", *metrics)))
    out = pathlib.Path(args.out)
    print(f"results: {out / 'results.csv'}; plots: {out / 'final_task_error.png'}, {out / 'max_stretch_ratio.png'}")
    return 1 if any(r.get("error") for r in rows) else 0


def _cmd_bench(args, parser) -> int:
    tasks = _csv(args.tasks) if args.tasks else list(task_ids())
    _check_names(parser, tasks)
    rows = bench(tasks, steps=args.steps, seed=args.seed)
    print(markdown_table(rows, ("task", "points", "steps", "reset_s", "step_ms", "steps_per_s", "realtime_factor"),
                         fmt=".3g"))
    print("(zero controller; step = controller + simulation + observations; real-time factor = dt / step)")
    return 0


def _cmd_reproduce(args, parser) -> int:
    tasks = _csv(args.tasks) if args.tasks else None
    _check_names(parser, tasks or ())
    _writable_folder(parser, args.out, "--out")
    report, failed = reproduce(args.out, quick=args.quick, steps=args.steps, workers=args.workers, seed=args.seed,
                               tasks=tasks)
    print(f"report: {report}")
    for f in failed:
        print(f"failed: {f}", file=sys.stderr)
    return 1 if failed else 0


def _quiet_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bars (they are drawn only when stderr is a "
                   "terminal)")


class _DefaultsShown(argparse.ArgumentDefaultsHelpFormatter):
    """Shows an option's default unless there is nothing to show (``None``, a flag) or its help
    already says it."""

    def _get_help_string(self, action) -> str:
        text = action.help or ""
        nothing = action.default is None or action.default is False or action.default == argparse.SUPPRESS
        if nothing or "default" in text:
            return text
        return super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dirigid", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser = functools.partial(sub.add_parser, formatter_class=_DefaultsShown)
    p = sub.add_parser("list", help="list tasks and controllers")
    p.set_defaults(handler=_cmd_list, parser=p)

    p = sub.add_parser("run", help="run one episode and print its metrics",
                       description="Run one episode of a registered task (DOMAIN TASK, e.g. `rope wrapping_cylinder`; "
                                   "`dirigid list` shows them) with a controller, print its metrics and optionally "
                                   "write a Rerun recording.")
    p.add_argument("domain", help="rope or cloth")
    p.add_argument("task", help="a task of that domain (dirigid list)")
    p.add_argument("--controller", default="zero", help="a registered controller (dirigid list)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="controller option (repeatable)")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="episode seed (start pose, vertex noise)")
    p.add_argument("--steps", type=int, default=None, help="control steps (default: the task's limit)")
    p.add_argument("--gripper", choices=("floating", "iiwa"), default="floating",
                   help="free-floating grippers or iiwa arms with hands")
    p.add_argument("--rrd", default=None, help="write a Rerun recording to this path")
    _quiet_option(p)
    p.set_defaults(handler=_cmd_run, parser=p)

    p = sub.add_parser("compare", help="controllers x tasks x seeds episodes: a CSV, a table and plots",
                       description="Run every controller variant x task x seed episode (a variant: a controller "
                                   "with its defaults, or one combination of a --grid), one row each in "
                                   "OUT/results.csv as it ends, then a table and plots.")
    p.add_argument("--controllers", default=None, help="comma-separated controller names, run with their defaults "
                   "(a controller with a --grid runs its grid instead)")
    p.add_argument("--grid", action="append", metavar="CONTROLLER:OPTION=V1,V2,...",
                   help="sweep a controller option (repeatable; values read as --set values are; several "
                   "options of one controller multiply, e.g. --grid dirigid:s_s=0.4,0.6 --grid dirigid:k_g=2,4)")
    p.add_argument("--tasks", default=None, help="comma-separated domain.task ids (default: the control tasks)")
    p.add_argument("--seeds", type=_seeds, default=[0], help="comma-separated seeds (default: 0)")
    p.add_argument("--steps", type=int, default=None, help="at most this many steps per episode")
    p.add_argument("--workers", type=int, default=1, help="episodes at once: worker processes, or the CPUs of a "
                   "local Ray runtime (a cluster's --address: its own CPUs)")
    p.add_argument("--backend", choices=BACKENDS, default="local", help="local: a process pool on this machine; "
                   "ray: one Ray task per episode (pip install -e \".[ray]\")")
    p.add_argument("--address", default=None, help="with --backend ray: the cluster to run on (auto: the one "
                   "`ray start` joined this machine to; default: a local Ray runtime of --workers CPUs)")
    p.add_argument("--runtime-env", type=_json_object, default=None, metavar="JSON",
                   help="with --backend ray: Ray's runtime_env, e.g. '{\"working_dir\": \".\"}' to ship this "
                   "checkout to nodes where dirigid is not installed")
    p.add_argument("--out", default="compare", help="output folder (results.csv, plots)")
    p.add_argument("--gripper", choices=("floating", "iiwa"), default="floating",
                   help="free-floating grippers or iiwa arms with hands")
    p.add_argument("--record", action="store_true", help="also write a Rerun recording per episode")
    p.add_argument("--resume", action="store_true", help="keep OUT/results.csv and skip the episodes in it")
    _quiet_option(p)
    p.set_defaults(handler=_cmd_compare, parser=p)

    p = sub.add_parser("bench", help="simulation speed of each task (zero controller)")
    p.add_argument("--tasks", default=None, help="comma-separated domain.task ids (default: all)")
    p.add_argument("--steps", type=int, default=100, help="control steps timed per task")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="episode seed")
    _quiet_option(p)
    p.set_defaults(handler=_cmd_bench, parser=p)

    p = sub.add_parser("reproduce", help="the paper's experiments into OUT/REPORT.md")
    p.add_argument("--out", default="reproduce", help="output folder (REPORT.md, figures, JSON)")
    p.add_argument("--quick", action="store_true", help="a smoke test, about 80 s on 2 cores: the model-accuracy "
                   "episodes run in full (their phases need the whole script), the controller experiments a few "
                   "steps each")
    p.add_argument("--steps", type=int, default=None, help="at most this many steps in the model-accuracy "
                   "episodes (and in a --tasks comparison); the paper's controller experiments then run "
                   "shortened, as with --quick")
    p.add_argument("--workers", type=int, default=1, help="worker processes for the controller episodes")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="episode seed")
    p.add_argument("--tasks", default=None, help="comma-separated domain.task ids to restrict the run to")
    _quiet_option(p)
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
    with progress.quiet(getattr(args, "quiet", False)):
        return args.handler(args, args.parser)


if __name__ == "__main__":
    sys.exit(main())
