"""Controllers for dirigid tasks, behind a registry.

>>> import controllers
>>> controllers.available()          # doctest: +SKIP
('benchmark', 'dirigid', 'dirigid_pgd', 'scripted', 'zero')
>>> ctrl = controllers.make("zero")
"""

from controllers.base import Controller, ControllerInfo
from controllers.registry import ENTRY_POINT_GROUP, available, get, make, make_config, register

__all__ = ["ENTRY_POINT_GROUP", "Controller", "ControllerInfo", "available", "get", "make", "make_config",
           "register"]
