"""Where the package's shared files (``config/``, ``launch/``, ``msg_docs/``) are at run time.

An installed copy finds them under ``<prefix>/share/robust_planner/`` (put
there by ``setup.py``'s ``data_files``, for colcon and pip alike): first through
the ament index (a sourced ROS 2 workspace), then by the prefix of the
installed package (an unsourced colcon install, a venv, ``pip --prefix``).
Only a source checkout (the package imported from the clone, e.g. an editable
install) falls back to the checkout itself.
"""
from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

from ..errors import ConfigError

__all__ = ["share_dir", "config_file", "PACKAGE"]

PACKAGE = "robust_planner"


def _is_share(path: Path) -> bool:
    return (path / "package.xml").is_file() and (path / "config").is_dir()


@lru_cache(maxsize=1)
def share_dir() -> Path:
    """The folder holding ``package.xml``, ``config/``, ``launch/`` and ``msg_docs/``.

    Raises
    ------
    ConfigError
        When no installed share folder (and no checkout) can be found.
    """
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            found = Path(get_package_share_directory(PACKAGE))
            if _is_share(found):
                return found
        except (PackageNotFoundError, LookupError, ValueError, OSError):  # OSError: AMENT_PREFIX_PATH unset
            pass
    except ImportError:
        pass
    here = Path(__file__).resolve().parents[1]  # the robust_planner package folder
    # <prefix>/lib/pythonX.Y/site-packages/robust_planner -> <prefix>/share/robust_planner
    for prefix in (Path(sys.prefix), *here.parents):
        cand = prefix / "share" / PACKAGE
        if _is_share(cand):
            return cand
    checkout = here.parent
    if (checkout / "setup.py").is_file() and _is_share(checkout):
        return checkout
    raise ConfigError(f"cannot find the share folder of {PACKAGE} (share/{PACKAGE}/config); "
                      "is the package installed (pip install . or colcon build)?")


def config_file(name: str) -> Path:
    """A config file shipped with the package, e.g. ``config_file("flexible_joint.yaml")``."""
    path = share_dir() / "config" / name
    if not path.is_file():
        raise ConfigError(f"{path}: no such config file shipped with {PACKAGE}")
    return path
