"""Time budgets for the command line: a whole command (``--timeout``) and a model's import and derivation
(``--model-timeout``), and progress bars for long work.

A budget is a deadline on the process's real-time timer (``SIGALRM``): when it passes, the exception the
budget names is raised in the main thread, wherever the work is, so the command ends with one line and
writes nothing (outputs are committed only at the end). Budgets nest: the timer is armed for the nearest
deadline, and re-armed for the next one when that budget ends. Outside the main thread (a node's worker
thread) a budget does nothing; the planner node's solves have their own process budget (``solve_timeout``).
"""
from __future__ import annotations

import math
import signal
import sys
import threading
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterable, Iterator, TypeVar

from ..errors import InfeasibleError, ModelError

__all__ = ["TimeBudgetError", "budget", "model_budget", "set_model_timeout", "MODEL_TIMEOUT", "progress",
           "set_progress", "tick", "close_tickers", "ticking"]

T = TypeVar("T")

MODEL_TIMEOUT = 60.0
"""(s) The default budget of a model file's import and of one symbolic derivation."""

_model_timeout = [MODEL_TIMEOUT]
_deadlines: list[tuple[float, Callable[[], BaseException]]] = []
_progress = [False]


class TimeBudgetError(InfeasibleError, TimeoutError):
    """The command ran past its ``--timeout``: a failure of the request (exit 1), nothing written."""


class _Expired(BaseException):
    """Raised by the timer in the middle of the work: a BaseException, so that no ``except Exception`` of the
    work swallows it; its budget turns it into the error it names at its own boundary."""

    def __init__(self, entry: tuple[float, Callable[[], BaseException]]) -> None:
        super().__init__()
        self.entry = entry


def _arm() -> None:
    if not _deadlines:
        signal.setitimer(signal.ITIMER_REAL, 0)
        return
    left = min(d for d, _ in _deadlines) - time.monotonic()
    signal.setitimer(signal.ITIMER_REAL, max(left, 1e-3))


def _expired(_signum: int, _frame: Any) -> None:
    now = time.monotonic()
    due = [entry for entry in _deadlines if entry[0] <= now + 1e-3]
    if not due:
        _arm()
        return
    raise _Expired(min(due, key=lambda e: e[0]))


@contextmanager
def budget(seconds: float | None, error: Callable[[], BaseException]) -> Iterator[None]:
    """Raise ``error()`` in the main thread if the block runs past ``seconds`` (None or 0: no budget)."""
    if not seconds or not math.isfinite(seconds) or threading.current_thread() is not threading.main_thread():
        yield
        return
    entry = (time.monotonic() + seconds, error)
    if not _deadlines:
        signal.signal(signal.SIGALRM, _expired)
    _deadlines.append(entry)
    _arm()
    try:
        yield
    except _Expired as exc:
        if exc.entry is not entry:
            raise  # an outer budget's
        raise error() from None
    finally:
        _deadlines.remove(entry)
        _arm()


def set_model_timeout(seconds: float) -> None:
    """The budget of every model import and derivation from now on (0: none)."""
    _model_timeout[0] = float(seconds)


@contextmanager
def model_budget(what: str) -> Iterator[None]:
    """The model budget around ``what`` (a model file's import, a derivation)."""
    limit = _model_timeout[0]
    with budget(limit, lambda: ModelError(
            f"{what} took longer than {limit:g} s (--model-timeout; a model file should avoid slow work at import, "
            "e.g. sp.simplify of large expressions)")):
        yield


def set_progress(on: bool) -> None:
    """Show progress bars (the command line sets this when stderr is a terminal)."""
    _progress[0] = bool(on)


def progress(items: Iterable[T], total: int | None = None, what: str = "") -> Iterable[T]:
    """``items``, with a progress bar on stderr when progress bars are on (:func:`set_progress`)."""
    if not _progress[0]:
        return items
    from tqdm import tqdm

    return tqdm(items, total=total, desc=what, file=sys.stderr, leave=False, dynamic_ncols=True)



_tickers: dict[str, Any] = {}


def tick(what: str, status: str = "") -> None:
    """One step of work of unknown length (``what``: a search), shown as a counter with ``status`` when
    progress bars are on; the counters are closed by :func:`close_tickers` (the command line's end)."""
    if not _progress[0]:
        return
    bar = _tickers.get(what)
    if bar is None:
        from tqdm import tqdm

        bar = _tickers[what] = tqdm(total=None, desc=what, file=sys.stderr, leave=False, dynamic_ncols=True)
    bar.set_postfix_str(status, refresh=False)
    bar.update(1)


def close_tickers(what: str | None = None) -> None:
    """Close the counter ``what`` (None: every one)."""
    for name in [what] if what is not None else list(_tickers):
        bar = _tickers.pop(name, None)
        if bar is not None:
            bar.close()


F = TypeVar("F", bound=Callable[..., Any])


def ticking(what: str) -> Callable[[F], F]:
    """Decorator: the steps of the function are ticked (:func:`tick`) as ``what``; its counter closes when it returns."""
    def wrap(fun: F) -> F:
        import functools

        @functools.wraps(fun)
        def run(*args: Any, **kwargs: Any) -> Any:
            try:
                return fun(*args, **kwargs)
            finally:
                close_tickers(what)

        return run  # type: ignore[return-value]

    return wrap
