"""The fleet (paper section 2): robot dynamics, controllers, strategies and simulation.

- :mod:`.dynamics`: models ``f(t, x, u, params)`` on ``(n, k)`` state arrays, RK4;
- :mod:`.control`: the tracking law of eq. (1), flocking, formations, convoy;
- :mod:`.strategies`: where each robot should be (the barrier of section 4.3, fronts);
- :mod:`.simulate`: runners of the section-2 controllers;
- :mod:`.failures`: robots that stop, go silent or drift (scenario ``failures:``).

Nothing here imports the observer: the fleet produces positions, the observer reads them.
"""
