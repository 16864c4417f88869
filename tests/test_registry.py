"""The controller registry: names, overrides mapped onto frozen configs, errors, entry-point plugins."""

from __future__ import annotations

import dataclasses
import sys
import textwrap

import numpy as np
import pytest

import controllers
from controllers import registry


def test_builtin_controllers_are_available():
    assert {"benchmark", "dirigid", "dirigid_pgd", "scripted", "zero"} <= set(controllers.available())


def test_overrides_map_onto_the_frozen_config():
    ctrl = controllers.make("dirigid", s_s=0.6, max_iter=5)
    assert ctrl.config.s_s == 0.6 and ctrl.config.max_iter == 5
    assert controllers.make("dirigid").config.s_s == 0.4
    with pytest.raises(dataclasses.FrozenInstanceError):
        ctrl.config.s_s = 0.1
    assert controllers.make("dirigid", l_c=1).config.l_c == 1.0  # an int is a fine float


def test_unknown_name_key_and_bad_type_raise_listing_what_is_valid():
    with pytest.raises(ValueError, match=r"unknown controller 'dirgid'.*benchmark.*dirigid_pgd"):
        controllers.make("dirgid")
    with pytest.raises(ValueError, match=r"no option\(s\) \['ss'\].*s_s"):
        controllers.make("dirigid", ss=0.5)
    with pytest.raises(ValueError, match=r"s_s must be float.*'high'"):
        controllers.make("dirigid", s_s="high")
    with pytest.raises(ValueError, match=r"max_iter must be int.*True"):
        controllers.make("dirigid", max_iter=True)
    with pytest.raises(ValueError, match="solver must be"):
        controllers.make("dirigid", solver="snopt")


def test_registering_needs_a_frozen_config():
    with pytest.raises(TypeError, match="frozen"):

        @controllers.register("broken")
        class Broken(controllers.Controller):
            @dataclasses.dataclass
            class Config:
                gain: float = 1.0

            def act(self, observation):
                return np.zeros(6)

    assert "broken" not in controllers.available()


def test_controller_must_be_reset_before_use():
    with pytest.raises(RuntimeError, match="reset"):
        controllers.make("zero")({})


def test_entry_point_plugin_is_found(tmp_path, monkeypatch):
    """A tiny installed distribution declaring a controller in the ``dirigid.controllers`` group."""
    (tmp_path / "dirigid_plugin_example.py").write_text(textwrap.dedent('''
        import dataclasses
        import numpy as np
        from controllers import Controller

        class HoldStill(Controller):
            @dataclasses.dataclass(frozen=True)
            class Config:
                gain: float = 0.0

            def act(self, observation):
                return np.zeros(self.scene.action_size)
    '''))
    dist = tmp_path / "dirigid_plugin_example-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: dirigid-plugin-example\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[dirigid.controllers]\nhold_still = dirigid_plugin_example:HoldStill\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        assert "hold_still" in registry.load_plugins()
        ctrl = controllers.make("hold_still", gain=2)
        assert ctrl.config.gain == 2.0 and "hold_still" in controllers.available()
    finally:
        registry._REGISTRY.pop("hold_still", None)
        sys.modules.pop("dirigid_plugin_example", None)
