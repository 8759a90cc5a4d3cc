"""Plant model registry.

A model is one module that defines ``MODEL`` (a :class:`~.base.Model`). The
built-in ones live in this package; a user model is either a module on the
Python path (``my_pkg.my_model``) or a file (``path/to/my_model.py``). The
solver never needs to change for a new model.
"""
from __future__ import annotations

import importlib
import importlib.util
import pkgutil
from functools import lru_cache
from pathlib import Path

from ..errors import ModelError
from .base import Joint, Model

__all__ = ["Joint", "Model", "get_model", "builtin_models"]


def builtin_models() -> list[str]:
    """Names of the models shipped with robust_planner."""
    return sorted(
        m.name for m in pkgutil.iter_modules(__path__) if m.name != "base" and not m.name.startswith("_")
    )


@lru_cache(maxsize=None)
def get_model(name: str) -> Model:
    """Load a model by built-in name, dotted module path, or ``.py`` file path."""
    if not isinstance(name, str) or not name:
        raise ModelError(f"model name must be a non-empty string, got {name!r}")
    if name.endswith(".py"):
        path = Path(name)
        if not path.is_file():
            raise ModelError(f"model file {name} does not exist")
        spec = importlib.util.spec_from_file_location(f"robust_planner_user_model_{path.stem}", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    elif name in builtin_models():
        module = importlib.import_module(f"{__name__}.{name}")
    elif "." in name:
        try:
            module = importlib.import_module(name)
        except ImportError as exc:
            raise ModelError(f"cannot import model module {name!r}: {exc}") from None
    else:
        raise ModelError(
            f"unknown model {name!r}; built-in models: {', '.join(builtin_models())}"
        )
    model = getattr(module, "MODEL", None)
    if not isinstance(model, Model):
        raise ModelError(f"model module {name!r} does not define MODEL = Model(...)")
    return model
