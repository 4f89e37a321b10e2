"""Conformance of `umr robot` with an independent rosbridge v2 client: roslibpy.

Run against a server started with the built-in simulated robot:

    python tests/python/roslibpy_conformance.py --port 9090

It advertises, publishes and subscribes on a topic of its own, advertises a service and calls
it through the server, calls the server's services (/rosapi/get_time, /umr/arm), receives the
simulated robot's state, and commands a short trajectory with heartbeats, which must move the
robot. Prints one JSON object with what it saw; exits non-zero when a step fails.
"""

import argparse
import json
import sys
import threading
import time

import roslibpy


def wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.01)
    raise TimeoutError(f"timed out waiting for {what}")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=9090)
    args = parser.parse_args()

    ros = roslibpy.Ros(host=args.host, port=args.port)
    ros.run(timeout=10)
    report = {"connected": ros.is_connected}

    # A topic of our own, through the relay and back.
    received = []
    chatter = roslibpy.Topic(ros, "/umr_conformance/chatter", "std_msgs/msg/String")
    chatter.subscribe(lambda m: received.append(m["data"]))
    chatter.advertise()
    time.sleep(0.2)
    for i in range(20):
        chatter.publish(roslibpy.Message({"data": f"hello {i}"}))
    wait_for(lambda: len(received) >= 20, 5, "our own messages")
    report["relayed"] = received[:20]

    # The simulated robot's state.
    states = []
    ee = roslibpy.Topic(ros, "/umr/ee_state", "geometry_msgs/msg/PoseStamped")
    ee.subscribe(lambda m: states.append(m))
    wait_for(lambda: len(states) >= 5, 5, "/umr/ee_state")
    first = states[-1]
    report["ee_frame_id"] = first["header"]["frame_id"]
    report["ee_start"] = [first["pose"]["position"][k] for k in "xyz"]

    # A service of our own, called through the server.
    def add(request, response):
        response["sum"] = request["a"] + request["b"]
        return True

    adder = roslibpy.Service(ros, "/umr_conformance/add", "example_interfaces/srv/AddTwoInts")
    adder.advertise(add)
    time.sleep(0.2)
    caller = roslibpy.Service(ros, "/umr_conformance/add", "example_interfaces/srv/AddTwoInts")
    report["service_sum"] = caller.call(roslibpy.ServiceRequest({"a": 20, "b": 22}), timeout=5)["sum"]

    # The server's own services.
    t = ros.get_time()
    report["server_time_s"] = t["secs"] + t["nsecs"] * 1e-9 if "secs" in t else t["sec"] + t["nanosec"] * 1e-9
    arm = roslibpy.Service(ros, "/umr/arm", "std_srvs/srv/SetBool")
    report["arm"] = dict(arm.call(roslibpy.ServiceRequest({"data": True}), timeout=5))

    # A trajectory: 5 cm along y in 1 s, with heartbeats at 20 Hz.
    heartbeat = roslibpy.Topic(ros, "/umr/heartbeat", "std_msgs/msg/UInt64")
    heartbeat.advertise()
    beating = threading.Event()
    beating.set()

    def beat():
        n = 0
        while beating.is_set():
            n += 1
            heartbeat.publish(roslibpy.Message({"data": n}))
            time.sleep(0.05)

    threading.Thread(target=beat, daemon=True).start()
    statuses = []
    # roslibpy has no handler for the `status` op (it logs "No handler registered"): add one,
    # so that a refusal's reason shows in the report.
    ros.factory.on_ready(lambda proto: proto._message_handlers.__setitem__("status", lambda m: statuses.append(dict(m))))
    time.sleep(0.2)
    start = states[-1]["pose"]
    points = []
    for i in range(11):
        pose = json.loads(json.dumps(start))
        pose["position"]["y"] += 0.005 * i
        points.append({
            "transforms": [{"translation": pose["position"], "rotation": pose["orientation"]}],
            "velocities": [],
            "accelerations": [],
            "time_from_start": {"sec": i // 10, "nanosec": (i % 10) * 100_000_000},
        })
    traj = roslibpy.Topic(ros, "/umr/ee_trajectory", "trajectory_msgs/msg/MultiDOFJointTrajectory")
    traj.advertise()
    time.sleep(0.1)
    traj.publish(roslibpy.Message({
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": report["ee_frame_id"]},
        "joint_names": ["ee"],
        "points": points,
    }))
    time.sleep(1.5)
    beating.clear()
    end = states[-1]["pose"]["position"]
    report["moved_y_m"] = end["y"] - start["position"]["y"]
    report["statuses"] = statuses
    report["subscribed_states"] = len(states)
    ros.terminate()
    print(json.dumps(report))
    ok = (
        report["relayed"] == [f"hello {i}" for i in range(20)]
        and report["service_sum"] == 42
        and report["arm"].get("success") is True
        and abs(report["moved_y_m"] - 0.05) < 1e-3
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
