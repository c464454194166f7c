"""The controllers, by name: ``adaptive`` (Theorem 1), ``linear`` (after Rahimi et al. 2012),
``pyragas`` (classical delayed feedback), ``none`` (open loop) and ``handover`` (linear, then
adaptive: the hand-over experiment), then those installed packages
declare under the entry-point group ``fomc.controllers`` (:mod:`fomc.model.registry`). Adding
one: a module with a :class:`~fomc.model.controllers.base.Controller` subclass whose ``name`` is
its registered name, declared as an entry point of your own package or, inside fomc, one entry in
``_REGISTRY``."""

from fomc.model.controllers.base import Controller
from fomc.model.registry import Registry

_REGISTRY = {
    "adaptive": "fomc.model.controllers.adaptive:Adaptive",
    "linear": "fomc.model.controllers.linear:Linear",
    "pyragas": "fomc.model.controllers.pyragas:Pyragas",
    "none": "fomc.model.controllers.none:OpenLoop",
    "handover": "fomc.model.controllers.handover:Handover",
}

CONTROLLERS = Registry(
    group="fomc.controllers", field="controller", kind="controller", builtins=_REGISTRY,
    accepts=lambda obj: isinstance(obj, type) and issubclass(obj, Controller),
    expected="a subclass of fomc.model.controllers.base.Controller", sort_names=False,
)  # fmt: skip


def controller_names() -> list[str]:
    return CONTROLLERS.names()


def controller_class(name: str) -> type[Controller]:
    """The controller class ``name``; an unknown name or a plugin that does not load is a
    :class:`~fomc.errors.FomcInputError` naming ``controller``."""
    return CONTROLLERS.get(name)


__all__ = ["CONTROLLERS", "Controller", "controller_class", "controller_names"]
