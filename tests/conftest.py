"""Test-wide settings: which tests the README's test command leaves to CI.

No rendering backend is set here: the package chooses one itself (headless by default), and the
tests see what a user sees.

``python -m pytest -q`` (the README's command) deselects the tests marked ``slow`` to stay under 3
minutes on a 2-core machine; CI runs them as well (``python -m pytest -q -m slow``). Slow are the
episodes on the tasks whose reset is slowest (their cloth settles on a table or over two cylinders:
2.5-5.6 s per reset, against 0.1-0.3 s for a rope) and the experiments run end to end.
"""

import pytest

SLOW_TASKS = ("cloth.pull_turn", "cloth.covering_two_cylinders")


def pytest_collection_modifyitems(config, items):
    for item in items:
        params = getattr(getattr(item, "callspec", None), "id", "")
        if any(task in params for task in SLOW_TASKS):
            item.add_marker(pytest.mark.slow)
