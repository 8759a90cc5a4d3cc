"""Service responses that reach a client whose discovery lags: what the middleware dropped is sent again.

A client sees a server (``wait_for_service``) once *its* side of the discovery has matched; the server's side,
its response writer matching the client's response reader, can come later, most under a burst of new
participants. rmw_fastrtps waits 100 ms for that match when a response is sent; when it is still missing it
drops the response, and rclpy only warns (``RuntimeWarning: failed to send response (timeout): client will
not receive response``). The client then waits for its own timeout and never learns that it was answered
(1 of 40 client processes in CI, 8 of 40 lifecycle calls before the load client waited for the match).

:class:`ServingNode` is the nodes' base class: every service it creates, the parameter services rclpy makes
in ``Node.__init__`` included, sends such a dropped response again from a thread of its own, every
:data:`RESEND_PERIOD` s for up to :data:`RESEND_WINDOW` s. A client that has gone ends the retries at once
(the middleware takes the response and sends it nowhere); a response is never sent twice (a dropped one was
never written).
"""
from __future__ import annotations

import threading
import time
import warnings
from typing import Any, Callable

from rclpy.node import Node
from rclpy.service import Service

__all__ = ["ServingNode", "RESEND_PERIOD", "RESEND_WINDOW", "DROPPED", "send_once"]

RESEND_PERIOD = 0.25
"""Seconds between two tries of a dropped response (each try itself waits up to 100 ms in the middleware)."""
RESEND_WINDOW = 30.0
"""Seconds after which a response that still reaches no client is given up, with a warning in the log."""
DROPPED = "failed to send response (timeout)"
"""The start of rclpy's warning for a response the middleware dropped."""

_SENDING = threading.Lock()
"""``warnings.catch_warnings`` changes process-wide state: one send watched at a time."""


def send_once(send: Callable[[Any, Any], None], response: Any, header: Any) -> bool:
    """Call ``send(response, header)``; False when the middleware dropped the response (rclpy's warning).

    Warnings of other kinds raised meanwhile (by this call or another thread) are issued again, through the
    warning filters, once the watch ends.
    """
    with _SENDING, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        send(response, header)
    delivered = True
    for w in caught:
        if issubclass(w.category, RuntimeWarning) and str(w.message).startswith(DROPPED):
            delivered = False
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return delivered


def resend(send: Callable[[Any, Any], None], response: Any, header: Any, name: str, log: Any) -> bool:
    """Try ``send`` again every :data:`RESEND_PERIOD` s until it is delivered or :data:`RESEND_WINDOW` s passed.

    True once delivered; False when the window ends first (logged as a warning) or the service is gone (its
    node destroyed: the send raises, nothing is logged).
    """
    end = time.monotonic() + RESEND_WINDOW
    tries = 1
    while time.monotonic() < end:
        time.sleep(RESEND_PERIOD)
        tries += 1
        try:
            if send_once(send, response, header):
                log.info(f"{name}: response delivered on try {tries} (the client's discovery lagged)")
                return True
        except Exception:  # noqa: BLE001 - the service or its context is gone: nobody left to answer
            return False
    log.warning(f"{name}: a response reached no client in {RESEND_WINDOW:g} s ({tries} tries): its response "
                "reader never matched")
    return False


class _Patient:
    """Mixed in before a :class:`rclpy.service.Service` class: a dropped response is sent again (:func:`resend`)."""

    _patient_log: Any
    srv_name: str

    def send_response(self, response: Any, header: Any) -> None:
        send = super().send_response  # type: ignore[misc]
        if not send_once(send, response, header):
            threading.Thread(target=resend, args=(send, response, header, self.srv_name, self._patient_log),
                             name="resend-response", daemon=True).start()


_CLASSES: dict[type, type] = {}


def make_patient(service: Service, log: Any) -> Service:
    """Turn ``service`` (made by ``Node.create_service``) into one that sends a dropped response again."""
    cls = type(service)
    if not issubclass(cls, _Patient):
        patient = _CLASSES.setdefault(cls, type("Patient" + cls.__name__, (_Patient, cls), {}))
        service.__class__ = patient
    service._patient_log = log  # type: ignore[attr-defined]
    return service


class ServingNode(Node):
    """A :class:`rclpy.node.Node` whose services (rclpy's parameter and type description services included)
    resend dropped responses."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        for service in self.services:  # made in Node.__init__, some (type description) not by create_service
            make_patient(service, self.get_logger())

    def create_service(self, *args: Any, **kwargs: Any) -> Service:
        return make_patient(super().create_service(*args, **kwargs), self.get_logger())
