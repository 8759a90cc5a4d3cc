"""Concurrent callers of a service: many client nodes calling at the same moment, every answer counted.

What a cell with several programs calling the planner at once looks like to the planner, and how a deployment
checks that it answers all of them: ``nodes`` client nodes (each a ``rclpy`` node of its own, in one context
of this process), each with ``calls`` requests in flight at once, all sent together once every node sees the
service. Each request ends in one of four ways, counted by what the *client* received:

* ``ok``: ``success`` true (for ``~/plan``: planned);
* ``busy``: ``success`` false and the message starts ``busy:`` (beyond the server's queue);
* ``refused``: ``success`` false for any other reason (an invalid request, no measured state, a failed plan);
* ``unanswered``: no response within ``timeout`` s of the burst (the request was lost).

Any service type can be sent from Python (:func:`burst` with a :class:`Target`): ``success`` and ``message``
are read from the response, or from its ``result`` (``successful``, ``reason``: the parameter services); a
response with neither (``lifecycle_msgs/GetState``) counts as ``ok``.

    python -m robust_planner.ros.load [--nodes 40] [--calls 1] [--timeout 120] [--service /planner_node/plan]
                                      [--wait-go] [--json]

``--wait-go`` prints ``ready`` once every node sees the service and sends the burst when a line arrives on
stdin: a test starts several such processes and releases them together. ``--json`` prints the
:class:`BurstResult` as one JSON object. Exit status 0 when every request was answered, 1 otherwise, 2 on a
usage error. DDS is left as the environment sets it (the caller confines it).
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

__all__ = ["Answer", "BurstResult", "KINDS", "Target", "burst", "classify", "main"]

_BURSTS = itertools.count()  # distinct node names for every burst of a process

SERVER_MATCH_TIME = 3.0
"""(s) Waited after every client saw the service, before the burst: the server's side of the matching. A client
sees the server before the server has matched the client's request writer, and a request written before that
match can be lost to the server (a volatile reader); 1 s lost one request of forty once, on a machine loaded
far beyond its two cores."""
TEARDOWN_TIMEOUT = 15.0
"""(s) How long the command line waits for the client nodes' teardown once it has printed the answers."""

KINDS = ("ok", "busy", "refused", "unanswered")
"""How a request of a burst ended (module doc)."""


@dataclass(frozen=True)
class Answer:
    """One request of a burst: which node sent it, what came back, and after how long.

    ``latency`` (s) is from the burst's start to the response; None when none came (``kind`` ``unanswered``).
    """

    node: int
    kind: str  # ok | busy | refused | unanswered
    message: str
    latency: float | None


@dataclass
class BurstResult:
    """The answers of one burst (see the module doc for the four kinds).

    ``counts`` maps each kind to its number of requests; ``success`` is true when every request was answered;
    ``message`` says so in one line.
    """

    answers: list[Answer] = field(default_factory=list)

    @property
    def counts(self) -> dict[str, int]:
        out = {k: 0 for k in KINDS}
        for a in self.answers:
            out[a.kind] += 1
        return out

    @property
    def success(self) -> bool:
        return self.counts["unanswered"] == 0

    @property
    def message(self) -> str:
        c = self.counts
        return (f"{len(self.answers)} requests: {c['ok']} ok, {c['busy']} busy, {c['refused']} refused, "
                f"{c['unanswered']} never answered")

    def to_dict(self) -> dict:
        return {"success": self.success, "message": self.message, "counts": self.counts,
                "answers": [asdict(a) for a in self.answers]}


def classify(response: Any) -> tuple[str, str]:
    """(kind, message) of a response: ``success``/``message``, else ``result.successful``/``result.reason``."""
    if hasattr(response, "success"):
        success, message = bool(response.success), str(getattr(response, "message", ""))
    elif hasattr(response, "result") and hasattr(response.result, "successful"):
        success, message = bool(response.result.successful), str(response.result.reason)
    else:
        return "ok", ""
    if success:
        return "ok", message
    return ("busy" if message.startswith("busy:") else "refused"), message


@dataclass(frozen=True)
class Target:
    """What a burst calls.

    ``service``: the fully qualified service name; ``srv_type``: its type (std_srvs/Trigger when None);
    ``request(i)``: the request node ``i`` sends (``srv_type.Request()`` when None); ``qos``: the clients'
    service QoS, rclpy's default (depth 10) when None. A client's response reader sees the responses to every
    client of the service, so under a burst a shallow one can lose its own
    (:data:`robust_planner.ros.qos.SERVICE_QOS` is deep enough).
    """

    service: str = "/planner_node/plan"
    srv_type: Any = None
    request: Callable[[int], Any] | None = None
    qos: Any = None


def burst(nodes: int = 40, calls: int = 1, timeout: float = 120.0, target: Target | None = None,
          discovery_timeout: float = 60.0, go: Callable[[], None] | None = None,
          report: Callable[[BurstResult], None] | None = None) -> BurstResult:
    """Send ``nodes * calls`` requests to ``target`` at once and count the answers.

    Parameters
    ----------
    nodes : int
        Client nodes (>= 1), each its own rclpy node in a context of this call's own.
    calls : int
        Requests each node has in flight at once (>= 1).
    timeout : float
        (s) How long after the burst a response may come; a request without one by then is ``unanswered``.
    target : Target, optional
        The service, its type, the requests and the clients' QoS (``Target()``: ``/planner_node/plan``).
    discovery_timeout : float
        (s) How long every node may take to see the service before the burst (else ``TimeoutError``).
    go : callable, optional
        Called once every node sees the service, right before the burst (``--wait-go`` blocks on stdin here).
    report : callable, optional
        Called with the result before the nodes are torn down (the command line prints it there).

    Raises ``ValueError`` for a bad count or timeout, ``TimeoutError`` when the service is not seen in time.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    _check(nodes, calls, timeout, discovery_timeout)
    target = target or Target()
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)  # the caller's handlers stay
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    made: list = []
    spinner = threading.Thread(target=_spin, args=(executor,), name="load-spin", daemon=True)
    try:
        clients = _clients(context, executor, nodes, target, made)
        spinner.start()
        for c in clients:
            if not c.wait_for_service(timeout_sec=discovery_timeout):
                raise TimeoutError(f"{target.service} not seen by every client node within {discovery_timeout:g} s")
        # a client sees the server before the server has matched the client's response reader, and a response
        # sent before that match reaches nobody: give the server's side of the discovery its time too
        time.sleep(SERVER_MATCH_TIME)
        if go is not None:
            go()
        result = _send(clients, calls, timeout, target)
        if report is not None:
            report(result)
        return result
    finally:
        for node in made:  # no callback runs on a node while it is destroyed
            executor.remove_node(node)
        _teardown(rclpy, executor, made, context, spinner)


def _check(nodes: Any, calls: Any, timeout: float, discovery_timeout: float) -> None:
    if not (isinstance(nodes, int) and nodes >= 1 and isinstance(calls, int) and calls >= 1):
        raise ValueError(f"nodes and calls must be integers >= 1, got nodes={nodes!r}, calls={calls!r}")
    if not (timeout > 0 and discovery_timeout > 0):
        raise ValueError(f"timeouts must be > 0 s, got timeout={timeout!r}, discovery_timeout={discovery_timeout!r}")


def _spin(executor: Any) -> None:
    from rclpy.executors import ExternalShutdownException

    try:
        executor.spin()
    except ExternalShutdownException:  # the context was shut down under it: the teardown
        pass


def _teardown(rclpy: Any, executor: Any, made: list, context: Any, spinner: threading.Thread) -> None:
    """Executor (and its spinning thread), clients, nodes, context: in that order."""
    executor.shutdown(timeout_sec=5.0)
    if spinner.is_alive():  # the context is destroyed below: the thread must no longer ask it ok()
        spinner.join(5.0)
    for node in made:
        for client in list(node.clients):
            node.destroy_client(client)
        node.destroy_node()
    rclpy.try_shutdown(context=context)
    context.destroy()


def _clients(context: Any, executor: Any, nodes: int, target: Target, made: list) -> list:
    """One node with one client of ``target`` per ``nodes``, added to ``executor`` (and to ``made``)."""
    from rclpy.node import Node
    from rclpy.qos import qos_profile_services_default
    from std_srvs.srv import Trigger

    clients = []
    for i in range(nodes):
        # a load client needs no parameter services and no /rosout: fewer endpoints for DDS to create and
        # match (Fast DDS has been seen to hang creating them when 40 processes start at once)
        node = Node(f"robust_planner_load_{os.getpid()}_{next(_BURSTS)}_{i}", context=context,
                    start_parameter_services=False, enable_rosout=False)
        made.append(node)
        clients.append(node.create_client(target.srv_type or Trigger, target.service,
                                          qos_profile=target.qos or qos_profile_services_default))
        executor.add_node(node)
    return clients


def _send(clients: list, calls: int, timeout: float, target: Target) -> BurstResult:
    """``calls`` requests from every client at once; the answers that came within ``timeout`` s, the rest
    ``unanswered``."""
    make = target.request or (lambda i: clients[i].srv_type.Request())
    done = threading.Semaphore(0)
    results: list[tuple[int, float, Any]] = []
    lock = threading.Lock()
    t0 = time.monotonic()

    def finished(i: int, fut: Any) -> None:
        with lock:
            results.append((i, time.monotonic() - t0, fut))
        done.release()

    pending: list[tuple[int, Any]] = []
    for _ in range(calls):
        for i, c in enumerate(clients):
            fut = c.call_async(make(i))
            fut.add_done_callback(lambda f, i=i: finished(i, f))
            pending.append((i, fut))
    deadline = t0 + timeout
    for _ in pending:
        if not done.acquire(timeout=max(0.0, deadline - time.monotonic())):
            break
    out = BurstResult()
    with lock:
        answered = {id(f) for _, _, f in results}
        for i, latency, fut in results:
            try:
                kind, message = classify(fut.result())
                out.answers.append(Answer(i, kind, message, latency))
            except Exception as exc:  # noqa: BLE001 - a failed call is an answer that says why
                out.answers.append(Answer(i, "refused", f"{type(exc).__name__}: {exc}", latency))
    out.answers += [Answer(i, "unanswered", f"no response within {timeout:g} s", None)
                    for i, fut in pending if id(fut) not in answered]
    for _, fut in pending:
        fut.cancel()  # a response after the deadline is not waited for
    return out


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m robust_planner.ros.load", description=__doc__.split("\n\n")[0])
    ap.add_argument("--nodes", type=int, default=40, help="client nodes (default 40)")
    ap.add_argument("--calls", type=int, default=1, help="requests in flight per node (default 1)")
    ap.add_argument("--timeout", type=float, default=120.0, help="(s) for the answers after the burst (120)")
    ap.add_argument("--service", default="/planner_node/plan", help="Trigger service (/planner_node/plan)")
    ap.add_argument("--client-qos", choices=("deep", "default"), default="deep",
                    help="the clients' service QoS: deep (SERVICE_QOS, as PlannerClient) or rclpy's default (depth 10)")
    ap.add_argument("--wait-go", action="store_true", help="print 'ready', send the burst on a line of stdin")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON object")
    return ap


def main(argv: list[str] | None = None) -> int:
    """The command line (module doc). Once the answers are printed the process exits (``os._exit``)."""
    args = _parser().parse_args(argv)
    import faulthandler
    import signal

    try:
        faulthandler.register(signal.SIGUSR1)  # a caller that waits on this process can see where it is
    except (ValueError, OSError, AttributeError):  # stderr without a file descriptor (captured)
        pass

    def go() -> None:
        print("ready", flush=True)
        sys.stdin.readline()

    from .qos import SERVICE_QOS

    target = Target(args.service, qos=SERVICE_QOS if args.client_qos == "deep" else None)
    reported = threading.Event()
    code = [0]

    def report(result: BurstResult) -> None:
        print(json.dumps(result.to_dict()) if args.json else result.message, flush=True)
        code[0] = 0 if result.success else 1
        reported.set()
        # the answers are out: end here, before the DDS teardown. rclpy's destroy_node can block in C++ with
        # the interpreter lock held (seen under load: the main thread could not even time out its join), and
        # the interpreter's exit can hang or abort ("terminate called without an active exception")
        sys.stderr.flush()
        os._exit(code[0])

    failed: list[BaseException] = []

    def run() -> None:
        try:
            burst(args.nodes, args.calls, args.timeout, target, go=go if args.wait_go else None, report=report)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            failed.append(exc)

    worker = threading.Thread(target=run, name="load-burst", daemon=True)
    worker.start()
    while worker.is_alive() and not reported.wait(0.1):
        pass
    worker.join(TEARDOWN_TIMEOUT)
    if failed and isinstance(failed[0], (ValueError, TimeoutError)):
        print(f"robust_planner.ros.load: error: {failed[0]}", file=sys.stderr)
        return 2
    if failed:
        raise failed[0]
    if worker.is_alive():
        print(f"robust_planner.ros.load: the DDS teardown took over {TEARDOWN_TIMEOUT:g} s; exiting without it",
              file=sys.stderr, flush=True)
    # the answers are out: the process ends here, not in the interpreter's exit, where rclpy's and Fast DDS's
    # threads and destructors can hang or abort under load ("terminate called without an active exception")
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code[0])


if __name__ == "__main__":
    sys.exit(main())
