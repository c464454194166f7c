"""Beyond sampling: the worst case inside a study's uncertainty box (:mod:`fomc.search.falsify`)
and failure probabilities too small for plain Monte Carlo (:mod:`fomc.search.rare`).

Both evaluate a whole population of scenarios per iteration, in one batch: a model
(:mod:`fomc.search.model`: a study's closed loop for one controller through
:func:`fomc.evaluate`, or any object with the same two members) maps a table of quantities to a
table of metrics; :mod:`fomc.search.space` maps the optimiser's unit cube and the standard-normal
space of subset simulation to the quantities' laws; :mod:`fomc.search.failure` parses a
requirement or failure expression ("steady_state_error > 0.1 or diverged") without ``eval``.
"""
