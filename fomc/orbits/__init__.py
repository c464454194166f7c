"""Unstable periodic orbits: harmonic balance on the Weyl form, the search, the checks."""

from fomc.orbits.harmonic_balance import Orbit, solve_harmonic_balance
from fomc.orbits.search import FoundOrbit, OrbitSearch, find_orbits

__all__ = ["FoundOrbit", "Orbit", "OrbitSearch", "find_orbits", "solve_harmonic_balance"]
