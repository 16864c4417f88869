"""Test-wide settings: which tests the README's test command leaves to CI.

The rendering backend is the package's own headless choice (``dirigid_suite.headless``), made here
because test modules import dm_control (third party, sorted first) before ``dirigid_suite``, and
dm_control fixes its OpenGL backend when its renderer is first imported.

``python -m pytest -q`` (the README's command) deselects the tests marked ``slow`` to stay under 3
minutes on a 2-core machine; CI runs them as well (``python -m pytest -q -m slow``). Slow are the
episodes on the tasks whose reset is slowest (their cloth settles on a table or over two cylinders:
2.5-5.6 s per reset, against 0.1-0.3 s for a rope) and the experiments run end to end.
"""

import pytest

from dirigid_suite.headless import choose_gl_backend

choose_gl_backend()

SLOW_TASKS = ("cloth.pull_turn", "cloth.covering_two_cylinders")


def pytest_collection_modifyitems(config, items):
    for item in items:
        params = getattr(getattr(item, "callspec", None), "id", "")
        if any(task in params for task in SLOW_TASKS):
            item.add_marker(pytest.mark.slow)
