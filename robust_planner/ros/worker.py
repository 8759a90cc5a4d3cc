"""Solves in a separate process: a time and a memory budget, and a stop that takes effect at once.

A :class:`SolveWorker` owns one child process (``python -m robust_planner.ros.worker``) that stays
alive between solves, so its derived-system caches stay warm. A request is a validated
configuration in its parameter form (:meth:`PlannerConfig.as_parameters`) and an optional start
state; the answer is a :class:`SolveOutcome`: plain data (the sampled trajectory, the goal's
holding effort), never compiled functions.

Budgets:

* memory: the child's address space is limited (``RLIMIT_AS``) to ``memory_mib``; a solve that
  needs more fails with a ``MemoryError``, reported as over the budget, and the child carries on;
* time: a solve that has not answered after ``timeout`` s is stopped by killing the child
  (SIGKILL: a solve cannot be interrupted from inside), and the next request starts a new one.

:meth:`SolveWorker.stop` kills the child: a node stopped mid-solve exits at once.

The wire format is a length-prefixed pickle over the child's stdin and stdout (the child is this
module, run by this interpreter: nothing else is ever unpickled).
"""
from __future__ import annotations

import gc
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import IO, Any

from ..util.process import die_with_parent
from ..errors import PlanInputError, PlannerError
from ..files.config import from_parameters
from ..dynamics.profile import sample
from ..dynamics.rest import holding_input
from ..util.budget import set_model_timeout
from ..methods import planning # noqa: F401

__all__ = ["SolveOutcome", "SolveWorker", "BudgetError", "solve", "FIGURES"]

_LEN = struct.Struct("<Q")
_MAX_MESSAGE = 1 << 31
MIN_MEMORY_MIB = 512
"""The least memory budget: the interpreter with numpy, scipy and sympy loaded needs about 300 MiB."""


class BudgetError(PlannerError, RuntimeError):
    """A solve went over its time or memory budget, or its process died."""


@dataclass(frozen=True)
class SolveOutcome:
    """What a solve gives back, as plain data.

    Attributes
    ----------
    success : bool
    message : str
        Why it failed ("" on success).
    summary : str
        :meth:`Plan.summary`.
    robust_terms : tuple of str
    duration : float
        (s) tf.
    effort_limit : float, tuple of float (one bound per effort input) or None
    samples : Samples or None
        The plan sampled at the configuration's period, with the exact end (see :func:`profile.sample`).
    holding : list of float or None
        Holding input at the goal (one per input).
    goal : list of float or None
        Goal state, shape (n,).
    timings : dict of str to float
        (s) The plan's time split (:attr:`Plan.timings`) and ``sampling``, the trajectory sampled.
    figures : dict of str to float
        The plan's ``cost``, ``peak_effort``, ``goal_error``, ``worst_energy`` and ``solve_time`` (s), as in
        :class:`Plan` (NaN where the method has none; empty for a failed plan).
    status : int
        :class:`~robust_planner.methods.result.Status` of the plan (0 success).
    """

    success: bool
    message: str
    summary: str = ""
    robust_terms: tuple[str, ...] = ()
    duration: float = 0.0
    effort_limit: float | tuple[float, ...] | None = None
    samples: Any = None
    holding: list[float] | None = None
    goal: list[float] | None = None
    timings: dict[str, float] = field(default_factory=dict)
    figures: dict[str, float] = field(default_factory=dict)
    status: int = 0


FIGURES = ("cost", "peak_effort", "goal_error", "worst_energy", "solve_time")
"""The figures of a plan a typed answer carries (:attr:`SolveOutcome.figures`)."""


def solve(parameters: dict[str, Any], start: list[float] | None) -> SolveOutcome:
    """Plan the configuration ``parameters`` from ``start`` (None: its start positions), and sample it."""

    cfg = from_parameters(parameters, "planner_node parameters")
    res = cfg.plan(start)
    if not res.success:
        return SolveOutcome(False, res.message, res.summary(), timings=dict(res.timings), status=int(res.status))
    t0 = time.perf_counter()
    samples, held = _sampled(res.profile(), cfg)
    timings = {**res.timings, "sampling": time.perf_counter() - t0}
    figures = {"cost": float(res.cost), "peak_effort": float(res.peak_effort), "goal_error": float(res.goal_error),
               "worst_energy": float(res.worst_energy), "solve_time": float(res.solve_time_s)}
    return SolveOutcome(True, "", res.summary(), tuple(res.robust_terms), float(res.duration),
                        res.effort_limit, samples, held, [float(v) for v in res.goal], timings, figures)


def _sampled(profile: Any, cfg: Any) -> tuple[Any, list[float]]:
    """``(samples, holding input)``: ``profile`` at ``cfg``'s period with the exact end, and the input that
    holds its goal (one per input)."""
    samples = sample(profile, cfg.sample_period, list(cfg.joint_names), exact_end=True)
    return samples, holding_input(cfg.model, profile.goal, cfg.parameters)[0].tolist()


def library_outcome(hit: Any, cfg: Any) -> SolveOutcome:
    """The answer of a library entry (:class:`~robust_planner.library.lookup.LibraryHit`) to ``cfg``'s
    request: its plan sampled at ``cfg``'s period with the exact end, as :func:`solve` samples a plan."""
    t0 = time.perf_counter()
    prof, plan = hit.profile, hit.plan
    samples, held = _sampled(prof, cfg)
    figures = {name: float("nan") if plan.get(key) is None else float(plan[key]) for name, key in (
        ("cost", "cost"), ("peak_effort", "peak_effort"), ("goal_error", "goal_error"),
        ("worst_energy", "worst_energy"), ("solve_time", "solve_time_s"))}
    return SolveOutcome(True, "", f"from library entry {hit.name} ({hit.key[:12]}): {hit.summary}",
                        tuple(plan.get("robust_parameters") or ()), float(prof.duration), plan.get("effort_limit"),
                        samples, held, [float(v) for v in prof.goal], {"library": time.perf_counter() - t0}, figures)


def _send(fh: IO[bytes], obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    fh.write(_LEN.pack(len(data)) + data)
    fh.flush()


def _recv(fh: IO[bytes]) -> Any:
    head = fh.read(_LEN.size)
    if len(head) < _LEN.size:
        raise EOFError
    (n,) = _LEN.unpack(head)
    if n > _MAX_MESSAGE:
        raise EOFError  # not our framing: treat the stream as broken
    data = fh.read(n)
    if len(data) < n:
        raise EOFError
    return pickle.loads(data)


class SolveWorker:
    """One solve process, started on first use (or by :meth:`start`), replaced when it is killed.

    Parameters
    ----------
    memory_mib : int
        Address-space limit of the process (MiB).
    """

    def __init__(self, memory_mib: int = 4096) -> None:
        self.memory_mib = int(memory_mib)
        self._wanted_mib = self.memory_mib
        self._proc: subprocess.Popen[bytes] | None = None
        self._lock = threading.Lock()
        self._stopped = False

    def start(self) -> None:
        """Start the process now (it loads the numerical core), so the first solve does not wait for it."""
        with self._lock:
            self._ensure()

    def _ensure(self) -> subprocess.Popen[bytes]:
        if self._stopped:
            raise BudgetError("the solve process was stopped (the node is shutting down)")
        if self._wanted_mib != self.memory_mib:
            self.memory_mib = self._wanted_mib
            self._kill()
        if self._proc is None or self._proc.poll() is not None:
            env = dict(os.environ)
            env.setdefault("OPENBLAS_NUM_THREADS", "1")  # one solve at a time: no BLAS thread pool to reserve
            self._proc = subprocess.Popen([sys.executable, "-m", "robust_planner.ros.worker", str(self.memory_mib)],
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        return self._proc

    def solve(self, parameters: dict[str, Any], start: list[float] | None, timeout: float) -> SolveOutcome:
        """Solve in the process; :class:`BudgetError` when over ``timeout`` s, the memory budget, or it died."""
        with self._lock:
            proc = self._ensure()
            assert proc.stdin is not None and proc.stdout is not None
            try:
                _send(proc.stdin, (parameters, start))
            except (BrokenPipeError, OSError):
                self._kill()
                raise BudgetError(self._died(proc)) from None
            t0 = time.monotonic()
            fd = proc.stdout.fileno()
            while True:
                left = timeout - (time.monotonic() - t0)
                if left <= 0:
                    self._kill()
                    raise BudgetError(f"over the time budget: no plan after {timeout:g} s (solve_timeout); "
                                      "the solve was stopped")
                ready, _, _ = select.select([fd], [], [], min(left, 0.5))
                if ready:
                    break
                if self._stopped:
                    raise BudgetError("the solve was stopped (the node is shutting down)")
            try:
                kind, value = _recv(proc.stdout)
            except (EOFError, OSError, pickle.UnpicklingError):
                self._kill()
                raise BudgetError(self._died(proc)) from None
        if kind == "memory":
            with self._lock:
                self._kill()  # its peak size says nothing about the next solve: a fresh process for it
            raise BudgetError(f"over the memory budget of {self.memory_mib} MiB (solve_memory_limit)")
        if kind == "refused":  # the request itself is invalid (PlanInputError in the solve process)
            raise PlanInputError(value)
        if kind == "error":
            raise PlannerError(value)
        assert isinstance(value, SolveOutcome), type(value)  # unpickled from our own child
        return value

    def _died(self, proc: subprocess.Popen[bytes]) -> str:
        if self._stopped:
            return "the solve was stopped (the node is shutting down)"
        code = proc.poll()
        if code is not None and code < 0:
            return f"the solve process died ({signal.Signals(-code).name})"
        return f"the solve process died (exit code {code})"

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()

    def stop(self) -> None:
        """Kill the process at once (a running solve ends with :class:`BudgetError`); no new one starts."""
        self._stopped = True
        proc = self._proc
        if proc is not None and proc.poll() is None:
            proc.kill()
            try:
                proc.wait(2.0)
            except subprocess.TimeoutExpired:
                pass

    @property
    def stopped(self) -> bool:
        """True once :meth:`stop` was called."""
        return self._stopped

    def set_memory(self, memory_mib: int) -> None:
        """A new memory budget, for the next solve (its process is replaced then); never waits."""
        self._wanted_mib = int(memory_mib)


def _die_with_parent() -> None:
    """Linux: SIGKILL this process when its parent dies (a node killed mid-solve leaves no solve behind);
    elsewhere the solve ends on its own, and the process at the closed stdin."""
    die_with_parent(signal.SIGKILL)


def _out_of_memory(limit: int) -> bool:
    """Whether this process's address space reached ``limit`` (bytes; within 64 MiB) at some point.

    The solver turns numerical exceptions (MemoryError included, and SuperLU's "not enough memory")
    into failed results, so a failure is put down to the budget by the process's peak size (VmPeak).
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmPeak:"):
                    return int(line.split()[1]) * 1024 >= limit - 64 * 2**20
    except (OSError, ValueError, IndexError):
        pass
    return False


def _serve(memory_mib: int) -> None:
    """The child's loop: read a request, answer it, until stdin closes."""
    import resource

    _die_with_parent()

    set_model_timeout(0)  # the node's solve_timeout bounds a solve, its derivation included
    limit = memory_mib * 2**20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    # the wire gets a descriptor of its own; fd 1 becomes stderr, so that anything a solve prints (Python,
    # or C libraries such as SuperLU writing to stdout) cannot corrupt it
    sys.stdout.flush()
    wire = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    stdin, stdout = sys.stdin.buffer, wire
    import numpy  # noqa: F401  - load the core before the first request

    frozen = False
    while True:
        try:
            parameters, start = _recv(stdin)
        except EOFError:
            return
        try:
            outcome = solve(parameters, start)
            answer: tuple[str, Any] = ("memory", None) if not outcome.success and _out_of_memory(limit) \
                else ("ok", outcome)
        except MemoryError:
            answer = ("memory", None)
        except PlanInputError as exc:
            answer = ("refused", str(exc))
        except PlannerError as exc:
            answer = ("memory", None) if _out_of_memory(limit) else ("error", str(exc))
        except Exception as exc:  # noqa: BLE001 - reported to the caller, the process carries on
            answer = ("error", f"{type(exc).__name__}: {exc}")
        try:
            _send(stdout, answer)
        except MemoryError:
            _send(stdout, ("memory", None))
        if not frozen:  # after the first (warm-up) plan: sympy, scipy and the compiled system are for good, so
            gc.freeze()  # the collector stops scanning them (a full collection took tens of ms in a solve)
            frozen = True


if __name__ == "__main__":
    from .worker import _serve as serve  # the module's own classes, not __main__'s, are pickled

    serve(int(sys.argv[1]))
