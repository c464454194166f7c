"""The plants, by name: fomc's own (``_REGISTRY``) and those installed packages declare under
the entry-point group ``fomc.plants`` (:mod:`fomc.model.registry`). Adding one: a module defining
a :class:`~fomc.model.plants.base.Plant` (see the contract in :mod:`fomc.model.plants.base`),
declared as an entry point of your own package (``examples/fomc-van-der-pol``), or, inside fomc,
one entry in ``_REGISTRY``."""

from fomc.model.plants.base import Plant, Scenario, drift, evaluate_plant
from fomc.model.registry import Registry

_REGISTRY = {
    "duffing": "fomc.model.plants.duffing:DUFFING",
    "gyro": "fomc.model.plants.gyro:GYRO",
}

PLANTS = Registry(
    group="fomc.plants", field="system", kind="plant", builtins=_REGISTRY,
    accepts=lambda obj: isinstance(obj, Plant), expected="a fomc.model.plants.base.Plant",
)  # fmt: skip


def plant_names() -> list[str]:
    return PLANTS.names()


def get_plant(name: str) -> Plant:
    """The plant ``name``; an unknown name or a plugin that does not load is a
    :class:`~fomc.errors.FomcInputError` naming ``system``."""
    return PLANTS.get(name)


__all__ = ["PLANTS", "Plant", "Scenario", "drift", "evaluate_plant", "get_plant", "plant_names"]
