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
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from .delivery import ServingNode
from ..errors import PlannerError
from ..models import get_model
from ..dynamics.rest import rest_from_positions
from ..analysis.plant import MoveReport, PlantSimulator
from ..analysis.sensing import Sensor
from ..files.parameters import PLANT, check_value
from .common import (declare_model_parameters, declare_table, log_environment, model_base_dir, refused,
    run_node, table_values)
from ..bag.keys import KEY_PLAN_ID, KEY_STARTED_AT, REJECTED_STATUS, RESIDUAL_STATUS
from .messages import plan_id_of, trajectory_to_move
from .planner_node import TRAJECTORY_QOS
from .qos import SERVICE_QOS

__all__ = ["PlantNode", "main"]

PLANT_BY_NAME = {p.name: p for p in PLANT}


class PlantNode(ServingNode):
    """The simulated plant: parameters from :data:`~robust_planner.files.parameters.PLANT`, the model's true values."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("plant_node", **kwargs)
        declare_table(self, [PLANT_BY_NAME["model"]])
        try:
            name = self.get_parameter("model").value
            self._model = model = get_model(name, model_base_dir(self.get_name(), name))
        except PlannerError as exc:
            raise SystemExit(f"plant_node: {exc}") from None
        log_environment(self, f"simulated plant {model.name}")
        declare_model_parameters(self, model, "true plant parameter")
        declare_table(self, [p for p in PLANT if p.name != "model"], {"joint_names": [j.name for j in model.joints]})
        v = table_values(self, PLANT, "plant_node")
        gp = self.get_parameter
        try:
            params = model.parameter_values({n: gp(f"model_parameters.{n}").value for n in model.param_names})
            x0 = rest_from_positions(model, v["start_positions"], params)
        except PlannerError as exc:
            raise SystemExit(f"plant_node: invalid parameters: {exc}") from None
        self._names = v["joint_names"] or [j.name for j in model.joints]
        if len(self._names) != len(model.joints) or len(set(self._names)) != len(self._names):
            raise SystemExit(f"plant_node: invalid parameters: joint_names must be {len(model.joints)} distinct "
                             f"names, got {self._names}")
        self._sim = PlantSimulator(model, params, v["mode"], v["kp"], v["kd"], 1.0 / v["integration_rate"],
                                   v["settle_time"], v["joint_damping"], x=np.asarray(x0, dtype=float))
        self._sensor = Sensor([model.state_units[model.state_index(j.position)] for j in model.joints],
                              v["encoder_counts"], v["position_noise"], v["velocity_noise"], v["measurement_delay"],
                              v["seed"])
        # the measurement model, said in every report (identification and the offline report read it)
        self._sensing = {name: v[name] for name in ("encoder_counts", "position_noise", "velocity_noise",
                                                    "measurement_delay", "joint_damping", "seed")}
        self._pos_i = [model.state_index(j.position) for j in model.joints]
        self._vel_i = [model.state_index(j.velocity) for j in model.joints]
        self._sim_time = bool(gp("use_sim_time").value)
        self._max_rtf = v["max_real_time_factor"]
        self._max_effort = v["max_effort"]
        self._publish_rate = v["publish_rate"]
        self._lock = threading.Lock()
        self._count = 0
        self._pending: tuple[int, Any, str] | None = None
        self._plan_id = ""
        self._started_at = 0.0
        # deep history: on simulated time the plant outruns its subscribers, and a reliable writer
        # with a short history would overwrite samples a recorder has not acknowledged yet
        self._js_pub = self.create_publisher(JointState, "/joint_states", 1000)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10) if self._sim_time else None
        self.create_subscription(JointTrajectory, "/planner_node/joint_trajectory", self._on_trajectory,
                                 TRAJECTORY_QOS)
        self._x0 = x0
        self.create_service(Trigger, "~/reset", self._on_reset, qos_profile=SERVICE_QOS)
        # the state they touch exists now: validate a set in on_set, apply it once accepted
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._apply)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="plant", daemon=True)
        self._thread.start()
        self.get_logger().info(f"plant {model.name} {params} in {self._sim.mode} mode, "
                               f"{'simulated' if self._sim_time else 'real'} time")

    def _on_set(self, params: list) -> SetParametersResult:
        """Check a set against the table; nothing is applied here (a rejected set changes nothing)."""
        reason = refused(params, PLANT_BY_NAME)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply(self, params: list) -> None:
        """Apply an accepted set to the simulator (post-set: every value of the set passed every check)."""
        with self._lock:
            for p in params:
                spec = PLANT_BY_NAME.get(p.name)
                if spec is None:
                    continue
                value = check_value(spec, p.value)
                if p.name in ("mode", "kp", "kd"):
                    setattr(self._sim, p.name, value)
                elif p.name == "settle_time":
                    self._sim.settle = value
                elif p.name == "max_real_time_factor":
                    self._max_rtf = value
                elif p.name == "max_effort":
                    self._max_effort = value
                elif p.name == "publish_rate":
                    self._publish_rate = value

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        flags = [j.actuated for j in self._model.joints]
        acts = [n for n, a in zip(self._names, flags) if a]
        act: str | list[str] = acts[0] if len(acts) == 1 else acts  # every actuated joint, each its own column
        self._count += 1
        try:
            move = trajectory_to_move(msg, act, f"move {self._count}", self._max_effort)
            with self._lock:
                self._sim.check(move)  # refused now, never after "executing"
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
        self._started_at = self._now_ns() * 1e-9  # on the clock of the /joint_states stamps (wall or sim)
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
        rate = self._publish_rate
        pub_t0, pub_k = sim.t, 0
        clock_every = max(1, int(round(1e-2 / sim.dt)))  # /clock at 100 Hz
        step = 0
        while not self._stop.is_set() and rclpy.ok(context=self.context):
            with self._lock:
                self._start_pending()
                busy = sim.busy or self._pending is not None
                report = sim.step()
                t = sim.t
                self._sensor.record(t, sim.x[self._pos_i], sim.x[self._vel_i])
            step += 1
            if report is not None:
                self._report(report)
            if self._clock_pub is not None and step % clock_every == 0:
                self._clock_pub.publish(Clock(clock=self._stamp()))
            new_rate = self._publish_rate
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
        q, v = self._sensor.measure(self._sim.t, x[self._pos_i], x[self._vel_i])
        msg.position = [float(val) for val in q]
        msg.velocity = [float(val) for val in v]
        msg.effort = [float(v) for v in m.joint_efforts(u)[0]]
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
                     KeyValue(key="kp", value=repr(float(self._sim.kp))),
                     KeyValue(key="kd", value=repr(float(self._sim.kd))),
                     KeyValue(key="settle_time", value=repr(float(self._sim.settle))),
                     *[KeyValue(key=name, value=repr(value)) for name, value in self._sensing.items()],
                     KeyValue(key="duration", value=f"{r.duration:.6f}"),
                     KeyValue(key="peak_effort", value=f"{r.peak_effort:.6g}"),
                     KeyValue(key="residual_energy", value=f"{r.residual_energy:.6e}")]
        st.values += [KeyValue(key=f"peak_to_peak.{n}", value=f"{v:.6e}") for n, v in by_joint]
        # for offline analysis: when the move started (plant clock, s) and the true parameters
        st.values.append(KeyValue(key=KEY_STARTED_AT, value=f"{self._started_at:.9f}"))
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
