"""A separate client process for the typed-service tests: ``python typed_caller.py N GOAL DURATION ...``.

Calls ``/planner_node/plan_motion`` N times in a row after a line on stdin (so that two such processes call at
the same moment), each time with goal GOAL (every joint) and the next DURATION of the list (cycled), and prints
one JSON line per answer: success, status, message, the trajectory's last point and its time from start.
"""
import json
import math
import sys

from robust_planner.ros.client import PlannerClient
from robust_planner_interfaces.srv import PlanMotion
from sensor_msgs.msg import JointState


def main() -> None:
    n, goal, durations = int(sys.argv[1]), float(sys.argv[2]), [float(d) for d in sys.argv[3:]]
    client = PlannerClient()
    try:
        assert client._params.wait_for_service(timeout_sec=60.0)
        print("ready", flush=True)
        sys.stdin.readline()
        for i in range(n):
            req = PlanMotion.Request(goal=JointState(name=["motor", "link"], position=[goal, goal]),
                                     duration=durations[i % len(durations)], effort_limit=math.nan)
            res = client.plan_motion(req, 120.0)
            last = res.trajectory.points[-1] if res.trajectory.points else None
            print(json.dumps({"success": res.success, "status": res.status, "message": res.message,
                              "duration": res.duration, "asked": req.duration,
                              "joint_names": list(res.trajectory.joint_names),
                              "end": list(last.positions) if last else None,
                              "end_time": (last.time_from_start.sec + last.time_from_start.nanosec * 1e-9)
                              if last else None}), flush=True)
    finally:
        client.close()


if __name__ == "__main__":
    main()
