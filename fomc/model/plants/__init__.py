"""The plants, by name. Adding one: a module defining a :class:`~fomc.model.plants.base.Plant`
(see the contract in :mod:`fomc.model.plants.base`) and one entry in ``_REGISTRY``."""

from importlib import import_module

from fomc.errors import FomcInputError
from fomc.model.plants.base import Plant, Scenario, drift, evaluate_plant

_REGISTRY = {
    "duffing": "fomc.model.plants.duffing:DUFFING",
    "gyro": "fomc.model.plants.gyro:GYRO",
}


def plant_names() -> list[str]:
    return sorted(_REGISTRY)


def get_plant(name: str) -> Plant:
    """The registered plant ``name``; an unknown name is a :class:`FomcInputError`."""
    if name not in _REGISTRY:
        raise FomcInputError("system", name, ", ".join(plant_names()))
    module, attribute = _REGISTRY[name].split(":")
    return getattr(import_module(module), attribute)


__all__ = ["Plant", "Scenario", "drift", "evaluate_plant", "get_plant", "plant_names"]
