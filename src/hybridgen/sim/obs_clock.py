"""robosuite's per-substep observable updates, with robosuite's pass only where one samples.

``MujocoEnv.step`` calls ``Observable.update`` on every observable at every physics substep
(19 calls x 25 substeps per control step for Square). All but one of those calls only add the
model timestep to a timer, or reset it at the end of a sampling period: an observable samples its
sensor once per period. When every enabled observable runs on one shared clock (same timer, period
and delay: robosuite's defaults, all at the control rate), :class:`ObservableClock` keeps that
timer itself, with the same float operations, and calls robosuite's ``_update_observables`` only
on the substeps where an observable samples, after setting every timer to what robosuite's own
calls would have made it. Same floats, same order, same sensor values. Otherwise (random delays,
mixed rates) it falls back to robosuite's call at every substep.
"""

from __future__ import annotations


class ObservableClock:
    """One control step's observable updates for a robosuite env (``begin``, ``substep`` x n, ``end``)."""

    def __init__(self, env) -> None:  # noqa: ANN001 - robosuite's env
        self.env = env
        self._shared: list | None = None
        self._t = 0.0
        self._sampled = False
        self._delay = 0.0
        self._period = 0.0

    def begin(self) -> None:
        """Check that the enabled observables share one clock; read it."""
        live = [o for o in self.env._observables.values() if o._enabled]
        if not live:
            self._shared = None
            return
        first = live[0]
        key = (first._time_since_last_sample, first._sampled, first._sampling_timestep, first._current_delay)
        same = all((o._time_since_last_sample, o._sampled, o._sampling_timestep, o._current_delay) == key for o in live)
        self._shared = live if same else None
        self._t, self._sampled, self._period, self._delay = key

    def substep(self) -> None:
        """After one physics substep: what ``MujocoEnv._update_observables()`` does then."""
        if self._shared is None:
            self.env._update_observables()
            return
        ts = self.env.model_timestep
        t = self._t + ts
        if not self._sampled and (self._period - self._delay >= t or t >= self._period):
            self._sync()
            self.env._update_observables()  # someone samples: robosuite's own pass
            self.begin()  # a sample draws each observable's next delay: re-check that they still share one clock
        elif t >= self._period:  # period over, sampled already: Observable.update only resets the timer
            self._t, self._sampled = t % self._period, False
            for o in self._shared:
                o._sampled = False
        else:
            self._t = t

    def end(self) -> None:
        """Leave every timer where robosuite's per-substep calls would have left it."""
        if self._shared is not None:
            self._sync()

    def _sync(self) -> None:
        for o in self._shared:
            o._time_since_last_sample = self._t
