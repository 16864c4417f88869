"""Progress on stderr, the one display of the command line, the experiments and the ``tools/`` scripts.

:func:`bar` counts runs, episodes or parts (its postfix says what is being done, environment builds
included), :func:`each` iterates under one; :func:`steps` counts the steps of one episode and is an observer of
:func:`~dirigid_suite.rollout.run_episode`; :func:`note` writes a line above the bars. All of them
draw only when stderr is a terminal and nobody asked for quiet (:func:`quiet`, the commands'
``--quiet``): a log file or a test's captured stderr gets nothing.

>>> with quiet(args.quiet), steps(500, "dirigid") as bar:        # doctest: +SKIP
...     run_episode(env, controller, steps=500, observers=(bar,))
"""

from __future__ import annotations

import contextlib
import contextvars
import sys

from tqdm import tqdm

# A context variable rather than a flag passed down every experiment: ``--quiet`` is the command's
# choice, and the experiments below it should not each take an argument for it.
_QUIET = contextvars.ContextVar("dirigid_quiet", default=False)


@contextlib.contextmanager
def quiet(on: bool = True):
    """No progress drawn inside the ``with`` block when ``on``."""
    token = _QUIET.set(bool(on))
    try:
        yield
    finally:
        _QUIET.reset(token)


def shown() -> bool:
    """Whether progress is drawn: stderr is a terminal and no caller asked for quiet."""
    return not _QUIET.get() and sys.stderr.isatty()


class StepBar(tqdm):
    """A tqdm bar that :func:`~dirigid_suite.rollout.run_episode` calls as an observer: one step per
    call. ``done`` counts the steps even when the bar is not drawn (a disabled tqdm bar counts
    nothing)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.done = 0

    def __call__(self, before, action, after, info) -> None:
        self.done += 1
        self.update(1)


def bar(total: int | None, desc: str, unit: str = "run") -> tqdm:
    """A bar of ``total`` ``unit`` s (``None``: unknown) on stderr, drawn only when :func:`shown`."""
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True, disable=not shown())


def each(items, desc: str, unit: str = "run", label=str):
    """``items`` one by one under a :func:`bar`, its postfix ``label(item)`` while the item is being
    worked on (the environment's build included)."""
    items = list(items)
    with bar(len(items), desc, unit) as shown_bar:
        for item in items:
            shown_bar.set_postfix_str(label(item))
            yield item
            shown_bar.update()


def steps(total: int | None, desc: str) -> StepBar:
    """A bar of the ``total`` steps of one episode, to pass to ``run_episode`` as an observer. It is
    left on screen only when no other bar is open (a run inside an experiment's bar is not)."""
    return StepBar(total=total, desc=desc, unit="step", file=sys.stderr, dynamic_ncols=True, leave=None,
                   disable=not shown())


def note(message: str) -> None:
    """``message`` on its own line on stderr, above any open bar, when progress is shown."""
    if shown():
        tqdm.write(message, file=sys.stderr)
