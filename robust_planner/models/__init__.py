"""Plant model registry.

A model is one module that defines ``MODEL`` (a :class:`~.base.Model`). The
built-in ones live in this package; a user model is either a module on the
Python path (``my_pkg.my_model``) or a file (``path/to/my_model.py``). The
solver never needs to change for a new model.

Every loaded model carries its :class:`ModelSource` (``model.source``): where
it came from, and for a file its content hash. Files that record a model
(PLAN.json) store the source, and readers of such files load user code only
when the user names it (:func:`model_for_record`): a data file never makes
the planner import and run a ``.py`` file.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import pkgutil
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import ModelError
from ..util.text import short as _short
from .base import Joint, Model
from ..util.inputs import regular_file
from ..util.budget import model_budget

__all__ = ["Joint", "Model", "ModelSource", "get_model", "builtin_models", "model_for_record", "resolve_model_ref"]


@dataclass(frozen=True)
class ModelSource:
    """Where a model was loaded from.

    Attributes
    ----------
    kind : str
        ``"builtin"``, ``"module"`` (dotted name on the Python path) or ``"file"``.
    ref : str
        The built-in name, the dotted module name, or the absolute path of the file.
    sha256 : str
        Hex digest of the module file's content ("" when there is no file).
    """

    kind: str
    ref: str
    sha256: str = ""

    def to_dict(self) -> dict[str, str]:
        return {"kind": self.kind, "ref": self.ref, "sha256": self.sha256}


def builtin_models() -> list[str]:
    """Names of the models shipped with robust_planner."""
    return sorted(
        m.name for m in pkgutil.iter_modules(__path__) if m.name != "base" and not m.name.startswith("_")
    )


def resolve_model_ref(name: Any, relative_to: str | Path | None = None) -> str:
    """The canonical reference of a model: a ``.py`` path made absolute (relative to ``relative_to``,
    e.g. the folder of the config file naming it, else the working directory); names unchanged."""
    if not isinstance(name, str) or not name.strip():
        raise ModelError(f"model must be a non-empty string (built-in name, module or .py file), got {name!r}")
    name = name.strip()
    if name.endswith(".py"):
        path = Path(name).expanduser()
        if not path.is_absolute():
            path = Path(relative_to or ".") / path
        return str(path.absolute())
    return str(name)


def get_model(name: str, relative_to: str | Path | None = None) -> Model:
    """Load a model by built-in name, dotted module path, or ``.py`` file path.

    A relative file path is taken relative to ``relative_to`` (default: the working directory).
    """
    return _load(resolve_model_ref(name, relative_to))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@lru_cache(maxsize=None)
def _load(ref: str) -> Model:
    if ref.endswith(".py"):
        path = Path(ref)
        if not path.exists():
            raise ModelError(f"model file {ref} does not exist")

        regular_file(path, "a model file", ModelError)
        spec = importlib.util.spec_from_file_location(f"robust_planner_user_model_{path.stem}", path)
        if spec is None or spec.loader is None:
            raise ModelError(f"model file {ref} cannot be loaded as a Python module")
        module = importlib.util.module_from_spec(spec)
        import sys

        keep = sys.dont_write_bytecode
        try:
            source = ModelSource("file", ref, _sha256(path))
            sys.dont_write_bytecode = True  # no __pycache__ left in the user's folder

            with model_budget(f"importing model file {ref}"):
                spec.loader.exec_module(module)
        except ModelError:
            raise
        except Exception as exc:  # the user's code: any error, reported in one line
            raise ModelError(f"model file {ref} failed to load: {type(exc).__name__}: {exc}") from None
        except (SystemExit, KeyboardInterrupt) as exc:  # sys.exit() or a raised KeyboardInterrupt at import
            what = f"called sys.exit({exc.code!r})" if isinstance(exc, SystemExit) else "raised KeyboardInterrupt"
            raise ModelError(f"model file {ref} failed to load: it {what} at import") from None
        finally:
            sys.dont_write_bytecode = keep
    elif ref in builtin_models():
        module = importlib.import_module(f"{__name__}.{ref}")
        source = ModelSource("builtin", ref)
    elif "." in ref:
        try:
            module = importlib.import_module(ref)
        except ImportError as exc:
            raise ModelError(f"cannot import model module {ref!r}: {exc}") from None
        except Exception as exc:
            raise ModelError(f"model module {ref!r} failed to load: {type(exc).__name__}: {exc}") from None
        file = getattr(module, "__file__", None)
        source = ModelSource("module", ref, _sha256(Path(file)) if file else "")
    else:
        raise ModelError(
            f"unknown model {ref!r}; built-in models: {', '.join(builtin_models())} (or a .py file or a module)"
        )
    model = getattr(module, "MODEL", None)
    if not isinstance(model, Model):
        raise ModelError(f"model module {ref!r} does not define MODEL = Model(...)")
    object.__setattr__(model, "source", source)
    return model


def model_for_record(name: Any, source: Any, model_file: str | None = None) -> Model:
    """The model a file (PLAN.json) says it was made with, loading user code only on the user's word.

    Parameters
    ----------
    name : str
        The model's name recorded in the file.
    source : dict or None
        The recorded :class:`ModelSource` (``kind``, ``ref``, ``sha256``); None in older files.
    model_file : str, optional
        A model the user named (``--model FILE``); its name, and for a file its content
        hash, must match the record.

    Raises
    ------
    ModelError
        When the record names a user model the user did not name, or the named one differs.
    """
    if not isinstance(name, str) or not name:
        raise ModelError(f"'model' must be a model name, got {_short(name)}")
    if source is not None and not (isinstance(source, dict) and isinstance(source.get("kind"), str)
                                   and isinstance(source.get("ref", ""), str)
                                   and isinstance(source.get("sha256", ""), str)):
        raise ModelError(f"'model_source' must be {{kind, ref, sha256}}, got {_short(source)}")
    kind = source["kind"] if source else "builtin"
    if model_file is not None:
        model = get_model(model_file)
        if name not in (model.name, model.source.ref):
            raise ModelError(f"the plan was made with model {name!r}, but --model {model_file} "
                             f"defines {model.name!r}")
        want = source.get("sha256", "") if source else ""
        if want and model.source.sha256 != want:
            raise ModelError(f"--model {model_file} differs from the file the plan was made with "
                             f"(sha256 {model.source.sha256[:12]}... against {want[:12]}...)")
        return model
    if kind == "builtin" and name in builtin_models() and (not source or source.get("ref") == name):
        return get_model(name)
    ref = source.get("ref", name) if source else name
    raise ModelError(f"its model {name!r} comes from {ref}, which a plan file cannot make run; "
                     f"name it yourself to load it: --model {ref}")
