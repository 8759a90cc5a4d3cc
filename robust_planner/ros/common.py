"""Pieces shared by the nodes: the Jazzy spin idiom and descriptor ranges."""
from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable


import rclpy
import rclpy.exceptions
from rcl_interfaces.msg import FloatingPointRange
from rclpy.node import Node
from ..errors import ConfigError
from ..files.parameters import check_value
from ..util.process import die_with_launcher

__all__ = ["fp_range", "run_node", "declare_model_parameters", "model_base_dir", "declare_table", "table_values",
           "refused", "log_environment"]


def fp_range(lo: float, hi: float) -> list[FloatingPointRange]:
    """``floating_point_range`` of a ParameterDescriptor: ``[lo, hi]``, any step."""
    return [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]


def declare_table(node: Node, params: Any, defaults: dict[str, Any] | None = None) -> None:
    """Declare every :class:`~robust_planner.files.parameters.Param` of ``params`` with its descriptor.

    The descriptor carries the doc (and unit), read-only, the range of a number (``floating_point_range`` or
    ``integer_range``: rclpy refuses a set outside it, with the reason), and the accepted values of a string
    as ``additional_constraints``. A ``double`` (or ``double[]``) is dynamically typed, so that an integer
    (``-p kp:=400``, ``k: 2`` in a params file) is accepted: the node's ``on_set`` checks it as a number
    (:func:`refused`), as it does a ``double or string``.
    ``defaults`` replaces table defaults that depend on the model (``joint_names``).
    """
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor

    for p in params:
        unit = f" ({p.unit})" if p.unit else ""
        desc = ParameterDescriptor(description=p.doc + unit, read_only=p.read_only,
                                   additional_constraints=p.range_doc(),
                                   dynamic_typing=p.type in ("double or string", "double", "double[]"))
        if p.type == "double" and (p.lo is not None or p.hi is not None):
            desc.floating_point_range = fp_range(-1e308 if p.lo is None else p.lo, 1e308 if p.hi is None else p.hi)
        elif p.type == "integer" and (p.lo is not None or p.hi is not None):
            desc.integer_range = [IntegerRange(from_value=int(p.lo if p.lo is not None else -2**63),
                                               to_value=int(p.hi if p.hi is not None else 2**63 - 1), step=0)]
        default = (defaults or {}).get(p.name, p.default)
        node.declare_parameter(p.name, default, desc)


def table_values(node: Node, params: Any, where: str) -> dict[str, Any]:
    """The node's current values of the table ``params``, each checked (:func:`check_value`) and normalised.

    Raises ``SystemExit`` with one line naming the parameter when a value (from the command line or a
    params file) is not valid: used once, at start.
    """

    out = {}
    for p in params:
        try:
            out[p.name] = check_value(p, node.get_parameter(p.name).value)
        except ConfigError as exc:
            raise SystemExit(f"{where}: invalid parameters: {exc}") from None
    return out


def refused(params: list, table: dict[str, Any]) -> str | None:
    """Why a parameter set is refused (the first bad value), or None; ``table`` maps names to Params.

    For ``on_set`` callbacks: the check only, nothing is applied (a rejected set changes nothing).
    """

    for p in params:
        spec = table.get(p.name)
        if spec is None:
            continue
        try:
            check_value(spec, p.value)
        except ConfigError as exc:
            return str(exc)
    return None


def log_environment(node: Node, what: str) -> None:
    """The node's first log line: its domain, discovery range and what it runs (e.g. the model)."""
    domain = os.environ.get("ROS_DOMAIN_ID") or "0 (ROS_DOMAIN_ID unset)"
    reach = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "SUBNET (unset)"
    node.get_logger().info(f"{node.get_fully_qualified_name()} on domain {domain}, discovery {reach}: {what}")


def model_base_dir(node_name: str, model: str, argv: list[str] | None = None, key: str = "model") -> str | None:
    """The folder a relative model file path is relative to: that of the ``--params-file`` that sets it.

    ``key`` names the parameter holding the path (``model``, ``joint_limits_file``).

    A node's parameters do not say which file they came from, so the ``--params-file`` arguments
    of the command line are read again; None (the working directory) when none of them sets ``model``.
    """
    import yaml

    args = list(sys.argv if argv is None else argv)
    files = [args[i + 1] for i, a in enumerate(args[:-1]) if a == "--params-file"]
    for f in reversed(files):  # the last file wins, as for the parameters themselves
        try:
            doc = yaml.safe_load(Path(f).read_text())
        except (OSError, UnicodeDecodeError, ValueError, yaml.YAMLError):
            continue
        if not isinstance(doc, dict):
            continue
        for section_name in (node_name, f"/{node_name}", "/**"):
            section = doc.get(section_name)
            params = section.get("ros__parameters") if isinstance(section, dict) else None
            if isinstance(params, dict) and params.get(key) == model:
                return str(Path(f).absolute().parent)
    return None


def declare_model_parameters(node: Node, model, role: str) -> None:
    """Declare ``model_parameters.NAME`` for every parameter of ``model`` (nominal value as default).

    The domain comes from the model's declaration (sympy ``positive=True`` and so on) and is checked
    by the node's config validation, which gives the reason on a rejected set.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    for name, nominal, unit in zip(model.param_names, model.nominal, model.param_units):
        dom = model.domain(name)
        node.declare_parameter(f"model_parameters.{name}", float(nominal), ParameterDescriptor(
            description=f"{role} {name} ({unit})", read_only=role.startswith("true"), dynamic_typing=True,
            additional_constraints="any finite value" if dom == "real" else f"finite and {dom} (model {model.name})"))


def run_node(factory: Callable[[], Node], argv: list[str] | None = None) -> None:
    """``rclpy.init()``, then ``try: spin`` and ``finally: destroy_node(); try_shutdown()``.

    SIGINT and SIGTERM end the spin; the node is destroyed before the context.
    """

    die_with_launcher()  # started by our launcher: stop with it
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        # SIGINT ends the spin as SIGTERM does, by rclpy's handler shutting the context down. Python's default
        # handler, which rclpy's calls after its own, would also raise KeyboardInterrupt wherever the main thread
        # is: inside a callback's write (the recorder's file then held one message more than metadata.yaml
        # said). An inherited SIG_IGN (a background job) stays as it is.
        signal.signal(signal.SIGINT, _no_interrupt)
    rclpy.init(args=argv if argv is not None else sys.argv)
    # rclpy's signal handling shuts the context down from a thread of its own; this one then gives the
    # teardown CLEANUP_TIMEOUT s, whatever the main thread is doing, and ends the process
    threading.Thread(target=_watch_shutdown, name="teardown-watchdog", daemon=True).start()
    node = None
    try:
        try:
            node = factory()
        except rclpy.exceptions.ParameterException as exc:  # a value rclpy refused at declaration: one line
            text = " ".join(str(exc).split())
            raise SystemExit(f"{Path(sys.argv[0]).stem or 'node'}: bad parameter: {text}") from None
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception:
        # SIGTERM shuts the context down from the signal handler; if that lands while the
        # executor builds its wait set, rclpy raises RCLError instead of ExternalShutdownException.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()  # the node's own cleanup (e.g. finalising a bag) first
        rclpy.try_shutdown()
        if any(t.name == "solve" and t.is_alive() for t in threading.enumerate()):
            # a solve still runs in its daemon thread: interpreter finalisation under it can fail (exit 120);
            # everything of ours is cleaned up, so leave at once
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)


def _no_interrupt(signum: int, frame: Any) -> None:
    """SIGINT's Python handler in a node: nothing (rclpy's handler, which runs first, shuts the context down)."""


CLEANUP_TIMEOUT = 5.0
"""(s) Longest a node's teardown may take after SIGINT/SIGTERM before the process exits anyway."""


def _watch_shutdown() -> None:
    while rclpy.ok():
        time.sleep(0.2)
    time.sleep(CLEANUP_TIMEOUT)
    _exit_after_cleanup_timeout()


def _exit_after_cleanup_timeout() -> None:
    print(f"[robust_planner] teardown took over {CLEANUP_TIMEOUT:g} s; exiting", file=sys.stderr, flush=True)
    os._exit(0)
