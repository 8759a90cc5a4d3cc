"""The derived systems that ship with the package: the built-in models' usual requests.

A fresh machine plans a built-in model without any symbolic work, because its canonical systems are
already in ``robust_planner/dynamics/derived/`` (:data:`~robust_planner.dynamics.derived_cache.SHIPPED`).
Rebuild them after a change to the generators (and raise
:data:`~robust_planner.dynamics.derived_cache.GENERATOR_VERSION`)::

    python -m robust_planner.dynamics.shipped
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..models import get_model
from . import derived_cache
from .derived_cache import FORMAT, SHIPPED
from .pmp import FUNCTIONS, generate
from .sensitivity import augment

__all__ = ["BUILTIN_REQUESTS", "shipped_keys", "sources_of", "build_shipped", "main"]

BUILTIN_REQUESTS: dict[str, tuple[tuple[str, ...], ...]] = {
    "flexible_joint": ((), ("k",), ("k^2",), ("J2",), ("k", "J2")),
    "flexible_joint_position": ((), ("k",)),
    "mass_spring": ((), ("k",), ("m",), ("k", "m")),
}
"""Built-in models and robustness terms whose systems ship (each unconstrained and constrained)."""


def shipped_keys() -> dict[str, tuple[str, tuple[str, ...], bool]]:
    """The key of every shipped request: key -> (model, terms, constrained)."""
    out = {}
    for name, requests in BUILTIN_REQUESTS.items():
        model = get_model(name)
        for terms in requests:
            for constrained in (False, True):
                out[derived_cache.key(model, terms, constrained)] = (name, terms, constrained)
    return out


def sources_of(name: str, terms: tuple[str, ...], constrained: bool) -> dict[str, str]:
    """The generated source of one request, derived now (function name -> source)."""
    system = generate(augment(get_model(name), terms), constrained)
    return {fn: str(getattr(system, fn).source) for fn in FUNCTIONS}


def build_shipped() -> list[Path]:
    """Derive the shipped entries again (and remove stale ones); returns the files written."""
    SHIPPED.mkdir(exist_ok=True)
    wanted = shipped_keys()
    for old in SHIPPED.glob("*.json"):
        if old.stem not in wanted:
            old.unlink()
    written = []
    for digest, (name, terms, constrained) in wanted.items():
        path = SHIPPED / f"{digest}.json"
        if path.exists():
            continue
        path.write_text(json.dumps({"format": FORMAT, "key": digest, "model": name, "terms": list(terms),
                                    "constrained": constrained, "sources": sources_of(name, terms, constrained)}),
                        encoding="utf-8")
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m robust_planner.dynamics.shipped``: rebuild the shipped entries, print the files written."""
    if argv is None:
        argv = sys.argv[1:]
    if argv:
        print("usage: python -m robust_planner.dynamics.shipped", file=sys.stderr)
        return 2
    for p in build_shipped():
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
