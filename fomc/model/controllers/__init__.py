"""The controllers, by name: ``adaptive`` (Theorem 1), ``linear`` (after Rahimi et al. 2012),
``pyragas`` (classical delayed feedback) and ``none`` (open loop). Adding one: a module with a
:class:`~fomc.model.controllers.base.Controller` subclass and an entry in ``_REGISTRY``."""

from importlib import import_module

from fomc.errors import FomcInputError
from fomc.model.controllers.base import Controller

_REGISTRY = {
    "adaptive": "fomc.model.controllers.adaptive:Adaptive",
    "linear": "fomc.model.controllers.linear:Linear",
    "pyragas": "fomc.model.controllers.pyragas:Pyragas",
    "none": "fomc.model.controllers.none:OpenLoop",
}


def controller_names() -> list[str]:
    return list(_REGISTRY)


def controller_class(name: str) -> type[Controller]:
    if name not in _REGISTRY:
        raise FomcInputError("controller", name, ", ".join(controller_names()))
    module, attribute = _REGISTRY[name].split(":")
    return getattr(import_module(module), attribute)


__all__ = ["Controller", "controller_class", "controller_names"]
