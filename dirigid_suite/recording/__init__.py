"""Rerun recording of rollouts: one ``.rrd`` file per episode, written while it runs, and read back.

>>> from dirigid_suite.recording import record_episode           # doctest: +SKIP
>>> result = record_episode("rollout.rrd", env, controller, steps=50)

:class:`Recorder` is an observer of :func:`dirigid_suite.rollout.run_episode`; the entity tree and the
timelines are described in :mod:`dirigid_suite.recording.recorder`. Only this subpackage imports
``rerun``.
"""

from dirigid_suite.recording._batch import BATCH_SECONDS, BATCH_STEPS
from dirigid_suite.recording._config import ARROW_SCALE, random_digest, recording_id, resolved_config
from dirigid_suite.recording._read import blueprint_count, read_recording
from dirigid_suite.recording._scene import default_blueprint
from dirigid_suite.recording.recorder import (
    APPLICATION_ID,
    CONTROL_METRICS,
    STATE_METRICS,
    Recorder,
    record_episode,
)

__all__ = [
    "APPLICATION_ID", "ARROW_SCALE", "BATCH_SECONDS", "BATCH_STEPS", "CONTROL_METRICS", "STATE_METRICS", "Recorder",
    "blueprint_count", "default_blueprint", "random_digest", "read_recording", "record_episode", "recording_id",
    "resolved_config",
]
