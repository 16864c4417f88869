"""Test-wide settings: headless rendering backend (dm_control otherwise probes for a display)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
