"""Registry of benchmark systems by their CLI name (``system=NAME``)."""

from __future__ import annotations

from systems.base import System
from systems.duffing import Duffing
from systems.lorenz import Lorenz
from systems.rossler import Rossler
from systems.vanderpol import VanDerPol

SYSTEMS: dict[str, type[System]] = {
    "lorenz": Lorenz,
    "vanderpol": VanDerPol,
    "duffing": Duffing,
    "rossler": Rossler,
}


def get_system(name: str) -> System:
    """The system registered as ``name``; a ``ValueError`` naming the allowed names otherwise."""
    if name not in SYSTEMS:
        raise ValueError(f"system: unknown system {name!r}; allowed: {', '.join(SYSTEMS)}")
    return SYSTEMS[name]()


__all__ = ["SYSTEMS", "System", "get_system"]
