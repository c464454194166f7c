"""What the instruments of :mod:`fomc.analysis` share: Student's t interval of a mean over
independent runs, and the memory their batched engine calls keep by default."""

import math

import numpy as np

#: the memory of the instruments' engine calls unless asked otherwise: compressed (its error at
#: 1e-10 is nearly the same for a base trajectory and a nearby copy, so their difference keeps it
#: only to O(separation))
DEFAULT_MEMORY = {"kind": "compressed", "tolerance": 1e-10}


def t_interval(values, confidence: float) -> tuple[float, float, float]:
    """(mean, half width, standard error) of Student's t interval of the mean of ``values``
    (nan half width and error for fewer than 2 values)."""
    from scipy.stats import t as student

    values = np.asarray(values, dtype=np.float64)
    mean = float(np.mean(values))
    if values.size < 2:
        return mean, float("nan"), float("nan")
    error = float(np.std(values, ddof=1) / math.sqrt(values.size))
    return mean, float(student.ppf(0.5 + confidence / 2, values.size - 1) * error), error
