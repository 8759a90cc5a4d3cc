"""The project's own test hosts: Linux network namespaces that a test makes itself (root and iproute2 needed).

``hosts(2)`` makes two namespaces joined by a veth pair, as two computers on one link (192.0.2.0/24, the
documentation range: nothing outside the pair is ever addressed); ``hosts(1)`` makes one with only its own
loopback. Each sees only its loopback and its end of the pair, so DDS with the default discovery range
(``SUBNET``) on domain 0 reaches the other host and nothing else on this machine or its network.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import uuid
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

import pytest

ROS_KEYS = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_STATIC_PEERS")


@dataclass
class Host:
    """One namespace: ``run`` prefix for a command, its interface and address."""

    name: str
    link: str | None
    address: str | None

    def cmd(self, *argv: str) -> list[str]:
        return ["ip", "netns", "exec", self.name, *argv]

    def links(self) -> list[str]:
        """The interfaces the namespace sees (names)."""
        out = subprocess.run(["ip", "-n", self.name, "-o", "link"], capture_output=True, text=True, check=True)
        return [line.split(":")[1].strip().split("@")[0] for line in out.stdout.splitlines()]

    def rx_bytes(self) -> int:
        """Bytes received on the namespace's veth end."""
        out = subprocess.run(self.cmd("cat", f"/sys/class/net/{self.link}/statistics/rx_bytes"),
                             capture_output=True, text=True, check=True, timeout=30)
        return int(out.stdout)


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=30)


def default_ros_env(**extra: str) -> dict[str, str]:
    """This process's environment without any ROS DDS setting: what a user who set nothing has."""
    env = {k: v for k, v in os.environ.items() if k not in ROS_KEYS}
    env.update(extra)
    return env


@contextmanager
def hosts(n: int) -> Iterator[list[Host]]:
    """``n`` (1 or 2) namespaces, removed on exit; the test is skipped, with the reason, without privileges."""
    if shutil.which("ip") is None:
        pytest.skip("iproute2's ip is not installed")
    tag = uuid.uuid4().hex[:6]
    names = [f"rp{tag}{c}" for c in "ab"[:n]]
    made: list[str] = []
    try:
        for name in names:
            try:
                _ip("netns", "add", name)
            except subprocess.CalledProcessError as exc:
                pytest.skip(f"cannot make a network namespace here: {exc.stderr.strip()}")
            made.append(name)
            _ip("-n", name, "link", "set", "lo", "up")
        out = [Host(name, None, None) for name in names]
        if n == 2:
            a, b = f"va{tag}", f"vb{tag}"
            _ip("link", "add", a, "type", "veth", "peer", "name", b)
            for host, link, addr in zip(out, (a, b), ("192.0.2.1", "192.0.2.2")):
                _ip("link", "set", link, "netns", host.name)
                _ip("-n", host.name, "addr", "add", f"{addr}/24", "dev", link)
                _ip("-n", host.name, "link", "set", link, "up")
                _ip("-n", host.name, "route", "add", "224.0.0.0/4", "dev", link)  # DDS discovery multicast
                host.link, host.address = link, addr
        yield out
    finally:
        for name in made:
            subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=30)
