"""``plant_node``: a simulated flexible joint that executes JointTrajectory messages.

It uses the same model code as the planner, with its own (true) parameter
values, and integrates the dynamics with RK4 at ``integration_rate`` Hz
(1 kHz or faster). See ``msg_docs/plant_node.md``.

* subscribes ``/planner_node/joint_trajectory`` (remappable);
* publishes ``/joint_states`` (position, velocity, effort of every joint);
* after each move and its settle window, logs the residual vibration and
  publishes it on ``/diagnostics``;
* real time by default; with ``use_sim_time`` it publishes ``/clock`` and
  runs a move as fast as it can.
"""
from __future__ import annotations

import threading
import time

import numpy as np
from typing import Any


import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ..errors import PlannerError
from ..models import get_model
from ..plant import MoveReport, PlantSimulator
from .common import declare_model_parameters, model_base_dir, fp_range, run_node
from .keys import KEY_PLAN_ID, KEY_STARTED_AT, REJECTED_STATUS, RESIDUAL_STATUS
from .messages import plan_id_of, trajectory_to_move
from .planner_node import TRAJECTORY_QOS

__all__ = ["PlantNode", "main"]


class PlantNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("plant_node", **kwargs)
        d = self.declare_parameter
        d("model", "flexible_joint", ParameterDescriptor(description="plant model", read_only=True))
        try:
            name = self.get_parameter("model").value
            self._model = model = get_model(name, model_base_dir("plant_node", name))
        except PlannerError as exc:
            raise SystemExit(f"plant_node: {exc}") from None
        declare_model_parameters(self, model, "true plant parameter")
        d("joint_names", [j.name for j in model.joints], ParameterDescriptor(
            description="joint names in /joint_states", read_only=True))
        d("start_positions", [0.1], ParameterDescriptor(
            description="initial joint positions (rad; one for all joints, or one each)", read_only=True))
        d("max_effort", 1e6, ParameterDescriptor(
            description="largest |effort| a trajectory may command (model units); beyond it the trajectory is "
                        "rejected", floating_point_range=fp_range(0.0, 1e9)))
        d("mode", "torque", ParameterDescriptor(
            description="execution: 'torque' (effort open loop) or 'position' (motor position loop)"))
        d("kp", 400.0, ParameterDescriptor(description="position loop gain (N m/rad)",
                                           floating_point_range=fp_range(0.0, 1e7)))
        d("kd", 40.0, ParameterDescriptor(description="position loop damping (N m s/rad)",
                                          floating_point_range=fp_range(0.0, 1e6)))
        d("integration_rate", 1000.0, ParameterDescriptor(
            description="RK4 integration rate (Hz)", read_only=True, floating_point_range=fp_range(1000.0, 1e6)))
        d("publish_rate", 100.0, ParameterDescriptor(
            description="/joint_states rate (Hz)", floating_point_range=fp_range(1.0, 1000.0)))
        d("max_real_time_factor", 0.0, ParameterDescriptor(
            description="on simulated time, how much faster than real time a move may run (0 = as fast as the "
                        "CPU allows); a recorder on sim time keeps up when this is moderate",
            floating_point_range=fp_range(0.0, 1000.0)))
        d("settle_time", 10.0, ParameterDescriptor(
            description="settle window after a move for the residual (s)", floating_point_range=fp_range(0.01, 600.0)))
        self.add_on_set_parameters_callback(self._on_set)
        gp = self.get_parameter
        try:
            params = model.parameter_values({n: gp(f"model_parameters.{n}").value for n in model.param_names})
        except PlannerError as exc:
            raise SystemExit(f"plant_node: model_parameters: {exc}") from None
        self._names = list(gp("joint_names").value)
        if len(self._names) != len(model.joints):
            raise SystemExit(f"plant_node: joint_names must have {len(model.joints)} entries")
        try:
            x0 = model.rest_state(list(gp("start_positions").value))
        except PlannerError as exc:
            raise SystemExit(f"plant_node: start_positions: {exc}") from None
        if not all(np.isfinite(x0)):
            raise SystemExit(f"plant_node: start_positions must be finite, got {list(gp('start_positions').value)}")
        if gp("mode").value not in ("torque", "position"):
            raise SystemExit(f"plant_node: mode must be 'torque' or 'position', got {str(gp('mode').value)[:40]!r}")
        self._sim = PlantSimulator(model, params, gp("mode").value, gp("kp").value, gp("kd").value,
                                   1.0 / gp("integration_rate").value, gp("settle_time").value,
                                   x=np.asarray(x0, dtype=float))
        self._sim_time = bool(gp("use_sim_time").value)
        self._max_rtf = float(gp("max_real_time_factor").value)
        self._lock = threading.Lock()
        self._count = 0
        self._pending: tuple[int, Any, str] | None = None
        self._plan_id = ""
        # deep history: on simulated time the plant outruns its subscribers, and a reliable writer
        # with a short history would overwrite samples a recorder has not acknowledged yet
        self._js_pub = self.create_publisher(JointState, "/joint_states", 1000)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10) if self._sim_time else None
        self.create_subscription(JointTrajectory, "/planner_node/joint_trajectory", self._on_trajectory,
                                 TRAJECTORY_QOS)
        self._x0 = x0
        self.create_service(Trigger, "~/reset", self._on_reset)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="plant", daemon=True)
        self._thread.start()
        self.get_logger().info(f"plant {model.name} {params} in {self._sim.mode} mode, "
                               f"{'simulated' if self._sim_time else 'real'} time")

    def _on_set(self, params: list) -> SetParametersResult:
        for p in params:
            if p.name == "mode" and p.value not in ("torque", "position"):
                return SetParametersResult(successful=False, reason="mode must be 'torque' or 'position'")
        with getattr(self, "_lock", threading.Lock()):
            if hasattr(self, "_sim"):
                for p in params:
                    if p.name in ("mode", "kp", "kd"):
                        setattr(self._sim, p.name, p.value)
                    if p.name == "max_real_time_factor":
                        self._max_rtf = float(p.value)
                    if p.name == "settle_time":
                        self._sim.settle = p.value
        return SetParametersResult(successful=True)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        act = self._names[[j.actuated for j in self._model.joints].index(True)]
        self._count += 1
        try:
            move = trajectory_to_move(msg, act, f"move {self._count}", self.get_parameter("max_effort").value)
        except (ValueError, PlannerError) as exc:
            self._reject(str(exc))
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with self._lock:
            # JTC's rule: a zero stamp starts on receipt, a later one waits for that time on the plant's clock
            self._pending = (stamp, move, plan_id_of(msg))
        self.get_logger().info(f"executing {move.label}: {move.t.size} points, {move.t[-1]:.3f} s, "
                               f"{self._sim.mode} mode" + (f", from t = {stamp * 1e-9:.3f} s" if stamp else ""))

    def _start_pending(self) -> None:
        """Start the received trajectory once the plant clock reaches its stamp (caller holds the lock)."""
        if self._pending is None:
            return
        stamp, move, plan_id = self._pending
        if stamp and self._now_ns() < stamp:
            return
        self._pending = None
        try:
            self._sim.start(move)
        except PlannerError as exc:  # e.g. a trajectory without effort in torque mode: keep the state
            self._reject(str(exc))
            return
        self._started_at = self._sim.t
        self._plan_id = plan_id

    def _reject(self, reason: str) -> None:
        """A trajectory that is not executed: logged and said on /diagnostics; the plant keeps its state."""
        self.get_logger().error(f"trajectory rejected: {reason}")
        st = DiagnosticStatus(level=DiagnosticStatus.ERROR, name=REJECTED_STATUS, message=reason,
                              hardware_id="simulated_" + self._model.name)
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self._stamp()
        self._diag_pub.publish(arr)

    def _now_ns(self) -> int:
        if self._sim_time:
            return int(round(self._sim.t * 1e9))
        return self.get_clock().now().nanoseconds

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            self._sim.reset(self._x0)
        response.success, response.message = True, f"plant at rest at its start state {self._x0}"
        return response

    def _stamp(self) -> Time:
        if self._sim_time:
            ns = int(round(self._sim.t * 1e9))
            return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        return self.get_clock().now().to_msg()

    def _loop(self) -> None:
        try:
            self._run()
        except Exception as exc:  # context shut down under us (SIGTERM): stop quietly
            if rclpy.ok(context=self.context):
                self.get_logger().error(f"plant loop stopped: {exc}")

    def _run(self) -> None:
        sim = self._sim
        wall0, t0, seg_factor = time.monotonic(), sim.t, 1.0
        # absolute schedules (sample k at t0 + k / rate): lateness never accumulates into the rate
        rate = self.get_parameter("publish_rate").value
        pub_t0, pub_k = sim.t, 0
        clock_every = max(1, int(round(1e-2 / sim.dt)))  # /clock at 100 Hz
        step = 0
        while not self._stop.is_set() and rclpy.ok(context=self.context):
            with self._lock:
                self._start_pending()
                busy = sim.busy or self._pending is not None
                report = sim.step()
                t = sim.t
            step += 1
            if report is not None:
                self._report(report)
            if self._clock_pub is not None and step % clock_every == 0:
                self._clock_pub.publish(Clock(clock=self._stamp()))
            new_rate = self.get_parameter("publish_rate").value
            if new_rate != rate:
                rate, pub_t0, pub_k = new_rate, t, 0
            if t >= pub_t0 + pub_k / rate - 1e-9:
                pub_k += 1
                self._publish_state()
            # pace: real time when idle; during a move on simulated time, as fast as allowed
            factor = self._max_rtf if (self._sim_time and busy) else 1.0
            if factor != seg_factor:
                wall0, t0, seg_factor = time.monotonic(), t, factor
            if factor > 0:
                ahead = (t - t0) / factor - (time.monotonic() - wall0)
                if ahead > 0.002:
                    time.sleep(ahead)

    def _publish_state(self) -> None:
        m, x, u = self._model, self._sim.x, self._sim.u
        msg = JointState()
        msg.header.stamp = self._stamp()
        msg.name = list(self._names)
        msg.position = [float(x[m.state_index(j.position)]) for j in m.joints]
        msg.velocity = [float(x[m.state_index(j.velocity)]) for j in m.joints]
        msg.effort = [float(u[m.effort_index]) if j.actuated else 0.0 for j in m.joints]
        self._js_pub.publish(msg)

    def _report(self, r: MoveReport) -> None:
        # by joint: the model's joint names key the report, this node's joint_names name them on the wire
        by_joint = [(n, r.peak_to_peak[j.name]) for n, j in zip(self._names, self._model.joints)]
        p2p = ", ".join(f"{n} {v:.5f}" for n, v in by_joint)
        text = (f"{r.label} done ({r.mode} mode, {r.duration:.3f} s, peak effort {r.peak_effort:.4f}): "
                f"residual peak-to-peak {p2p} rad; residual energy {r.residual_energy:.4e}")
        self.get_logger().info(text)
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name=RESIDUAL_STATUS,
                              message=text, hardware_id="simulated_" + self._model.name)
        st.values = [KeyValue(key="move", value=r.label), KeyValue(key="mode", value=r.mode),
                     KeyValue(key="duration", value=f"{r.duration:.6f}"),
                     KeyValue(key="peak_effort", value=f"{r.peak_effort:.6g}"),
                     KeyValue(key="residual_energy", value=f"{r.residual_energy:.6e}")]
        st.values += [KeyValue(key=f"peak_to_peak.{n}", value=f"{v:.6e}") for n, v in by_joint]
        # for offline analysis: when the move started (plant clock, s) and the true parameters
        st.values.append(KeyValue(key=KEY_STARTED_AT, value=f"{getattr(self, '_started_at', 0.0):.9f}"))
        st.values.append(KeyValue(key=KEY_PLAN_ID, value=self._plan_id))
        st.values += [KeyValue(key=f"model_parameters.{n}", value=repr(float(v)))
                      for n, v in self._model.parameter_values(dict(self._sim.parameters)).items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self._stamp()
        self._diag_pub.publish(arr)

    def destroy_node(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        super().destroy_node()


def main(argv: list[str] | None = None) -> None:
    run_node(PlantNode, argv)


if __name__ == "__main__":
    main()
