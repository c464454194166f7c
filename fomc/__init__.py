"""fomc: Monte Carlo robustness studies of controllers for fractional-order (Caputo) systems."""

import os as _os

# Taichi prints a banner on import; fomc's command line keeps stdout for its own output.
_os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")

__version__ = "0.1.0"
