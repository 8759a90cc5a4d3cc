"""Warm starts: the last plan of each problem class, the initial guess of the next request of that class.

A problem class is a model (the object), its robustness terms, whether its effort is limited and the smoothing
``nu``: one augmented system with one canonical system of equations. A solution of one request of the class,
rescaled to the next one's duration (costates like ``1/tf^2``), is a guess that Newton starts close to: the
next plan of a controller that re-plans from where it is, or of the same move again, needs one collocation
solve on the previous mesh instead of a coarse solve, a fine one and perhaps a continuation in ``nu``
(:func:`robust_planner.methods.collocation.solve`). When the warm solve fails or its plan fails validation,
the request is solved cold, as if there were no store.

The store is per process and holds the last successful collocation plan solved cold (from the linearised
problem's solution or an explicit guess: on a mesh of its own) of each of the :data:`CAPACITY` classes used last (a solution on its mesh: ``(2N, m)`` floats, under a megabyte for the crane's).
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from typing import TYPE_CHECKING, Sequence

if TYPE_CHECKING:
    from ..models.base import Model
    from .result import Plan

__all__ = ["WarmStarts", "STORE", "CAPACITY"]

CAPACITY = 8
"""Problem classes whose last plan :data:`STORE` keeps (the least recently used one goes first)."""

_Key = tuple[int, tuple[str, ...], bool, float]


class WarmStarts:
    """The last successful plan of each problem class (thread-safe: a node plans on a worker thread)."""

    def __init__(self, capacity: int = CAPACITY) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self._plans: OrderedDict[_Key, tuple[Model, Plan]] = OrderedDict()
        self._lock = threading.Lock()

    @staticmethod
    def _key(model: Model, robust: Sequence[str], limited: bool, nu: float) -> _Key:
        return id(model), tuple(robust), bool(limited), float(nu)

    def recall(self, model: Model, robust: Sequence[str], limited: bool, nu: float) -> Plan | None:
        """The last plan remembered for the class, or None."""
        key = self._key(model, robust, limited, nu)
        with self._lock:
            hit = self._plans.get(key)
            if hit is None or hit[0] is not model:  # an id reused by another model is not its class
                return None
            self._plans.move_to_end(key)
            return hit[1]

    def remember(self, plan: Plan) -> None:
        """Keep ``plan`` as its class's guess when it is a successful collocation plan (it has a solution)."""
        if not plan.success or plan.sol is None:
            return
        key = self._key(plan.model, plan.robust_terms, plan.effort_limit is not None, plan.nu)
        with self._lock:
            self._plans[key] = (plan.model, plan)
            self._plans.move_to_end(key)
            while len(self._plans) > self.capacity:
                self._plans.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._plans.clear()

    def __len__(self) -> int:
        with self._lock:
            return len(self._plans)


STORE = WarmStarts()
"""The process's store, read and filled by :func:`robust_planner.methods.collocation.solve`."""
