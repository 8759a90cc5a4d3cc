"""What a real drive's sensors report: encoder quantisation, Gaussian noise and a measurement delay.

The simulated plant (:mod:`robust_planner.ros.plant_node`) publishes ``/joint_states`` through a
:class:`Sensor`, so that what is recorded, and what identification (:mod:`robust_planner.analysis.identify`) fits,
looks like a measurement:

.. math::
    \\tilde q(t) = \\Delta \\operatorname{round}(q(t - \\tau) / \\Delta) + n_q,\\qquad
    \\tilde v(t) = v(t - \\tau) + n_v,\\qquad n_q \\sim N(0, \\sigma_q^2),\\ n_v \\sim N(0, \\sigma_v^2)

with the encoder resolution ``Delta = 2 pi / counts`` for a joint in rad (``1 / counts`` for one in m),
the delay ``tau`` and a seeded generator (reproducible runs).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

__all__ = ["Sensor"]


@dataclass
class Sensor:
    """Measurement model of the joints.

    Attributes
    ----------
    units : sequence of str
        Each joint's position unit (``rad`` or other), shape (n_joints,).
    counts : int
        Encoder counts per revolution (per metre for a linear joint); 0 = no quantisation.
    position_noise, velocity_noise : float
        Standard deviations (joint units, joint units/s); 0 = none.
    delay : float
        (s) The measurement shows the state this long ago.
    seed : int
        Seed of the noise generator.
    """

    units: Sequence[str]
    counts: int = 0
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    delay: float = 0.0
    seed: int = 0
    _history: deque[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=deque, repr=False)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._step = np.array([(2 * math.pi if u == "rad" else 1.0) / self.counts if self.counts else 0.0
                               for u in self.units])

    def record(self, t: float, positions: np.ndarray, velocities: np.ndarray) -> None:
        """The true joint state at plant time ``t`` (s); kept only as long as the delay needs."""
        if self.delay <= 0:
            return
        self._history.append((t, np.array(positions, dtype=float), np.array(velocities, dtype=float)))
        while len(self._history) > 1 and self._history[1][0] <= t - self.delay:
            self._history.popleft()

    def measure(self, t: float, positions: np.ndarray, velocities: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the sensors report at ``t`` given the true state now, shapes (n_joints,) each."""
        q, v = np.array(positions, dtype=float), np.array(velocities, dtype=float)
        if self.delay > 0 and self._history:
            # the latest recorded state at or before t - delay (the oldest one while the history is short)
            _, q, v = next((h for h in reversed(self._history) if h[0] <= t - self.delay), self._history[0])
            q, v = q.copy(), v.copy()
        on = self._step > 0
        q[on] = np.round(q[on] / self._step[on]) * self._step[on]
        if self.position_noise > 0:
            q = q + self._rng.normal(0.0, self.position_noise, q.shape)
        if self.velocity_noise > 0:
            v = v + self._rng.normal(0.0, self.velocity_noise, v.shape)
        return q, v
