"""A plan's start from a measurement: the state vector from joint positions and velocities, checked.

The planner node hands in what ``/joint_states`` said (names, positions, velocities and the age of the
sample); this module refuses what a plan must not start from and predicts the state forward when the
plan is to start later than the measurement (:func:`robust_planner.dynamics.rest.coast`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

from ..errors import PlanInputError
from ..models.base import Model
from ..dynamics.rest import coast

__all__ = ["Measurement", "StartRule", "measured_start"]


@dataclass(frozen=True)
class Measurement:
    """One measured joint state (sensor_msgs/JointState fields).

    Attributes
    ----------
    names : sequence of str
    positions, velocities : sequence of float
        (rad or m, rad/s or m/s), one per name.
    age : float
        (s) How old the measurement is.
    """

    names: Sequence[str]
    positions: Sequence[float]
    velocities: Sequence[float]
    age: float


@dataclass(frozen=True)
class StartRule:
    """How a measurement becomes a start state.

    Attributes
    ----------
    max_age : float
        (s) The oldest measurement accepted.
    delay : float
        (s) Predict the state this long past the measurement, under the input ``held`` (shape (n_u,);
        default 0): what the controller applies meanwhile, e.g. the holding effort of the previous plan's goal.
    topic : str
        The topic the measurement came on (for the messages).
    held : sequence of float or None
    """

    max_age: float
    delay: float = 0.0
    topic: str = "/joint_states"
    held: Sequence[float] | None = None


def measured_start(model: Model, joint_names: Sequence[str], meas: Measurement, parameters: Mapping[str, float],
                   rule: StartRule) -> list[float]:
    """The model state (shape (n,)) at ``rule.delay`` s after the measurement ``meas``.

    ``joint_names``: the planner's joint names, in the model's joint order.

    Raises
    ------
    PlanInputError
        Stale, missing a joint, without a velocity per joint, or not finite; the message says which.
    """
    names, positions, velocities, age = list(meas.names), meas.positions, meas.velocities, meas.age
    max_age, delay, topic, held = rule.max_age, rule.delay, rule.topic, rule.held
    if age > max_age:
        raise PlanInputError(f"the latest {topic} is {age:.2f} s old (max_state_age {max_age:g} s)")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise PlanInputError(f"{topic} names joint(s) {', '.join(twice)} more than once: which value is meant?")
    missing = [n for n in joint_names if n not in names]
    if missing:
        raise PlanInputError(f"{topic} lacks joint(s) {', '.join(missing)} (it has {', '.join(names) or 'none'})")
    if len(positions) != len(names) or len(velocities) != len(names):
        raise PlanInputError(f"{topic} is incomplete: a plan needs the position and velocity of every joint "
                             f"({len(names)} names, {len(positions)} positions, {len(velocities)} velocities)")
    x = [0.0] * model.n
    for j, n in zip(model.joints, joint_names):
        k = names.index(n)
        x[model.state_index(j.position)] = float(positions[k])
        x[model.state_index(j.velocity)] = float(velocities[k])
    if not all(math.isfinite(v) for v in x):
        raise PlanInputError(f"{topic} holds non-finite positions or velocities: {x}")
    return list(coast(model, x, parameters, delay, held)) if delay > 0 else x
