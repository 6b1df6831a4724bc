"""`mts-sim run --record FILE.mcap` read with the `mcap` / `mcap-ros2-support` Python readers
(what Foxglove's ROS 2 decoding is built on): a single-throw trial on kinematic arms (about
5 s), every topic decoded from CDR through the schema the file carries.

Run by scripts/test-python; the simulator binary is `$MTS_SIM_BIN`.
"""

import os
import subprocess

import pytest

mcap_ros2 = pytest.importorskip("mcap_ros2.reader")

ROOT = os.path.join(os.path.dirname(__file__), "..", "..", "..")


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    binary = os.environ.get("MTS_SIM_BIN")
    if not binary:
        pytest.skip("MTS_SIM_BIN not set (scripts/test-python sets it)")
    out = tmp_path_factory.mktemp("run")
    path = out / "trial.mcap"
    subprocess.run(
        [binary, "run", "--arms", "kinematic", "--errors", "none", "--ideal-camera",
         "--scenario", os.path.join(ROOT, "sim", "scenarios", "single-throw.json"),
         "--record", str(path), "--out", str(out), "--jobs", "1"],
        check=True, capture_output=True, text=True, timeout=300,
    )
    topics, first, counts, states = {}, {}, {}, []
    with open(path, "rb") as f:
        for m in mcap_ros2.read_ros2_messages(f):
            t = m.channel.topic
            topics.setdefault(t, m.schema.name)
            first.setdefault(t, m.ros_msg)
            counts[t] = counts.get(t, 0) + 1
            if t == "/task/state":
                states.append(m.ros_msg.string)
    return {"topics": topics, "first": first, "counts": counts, "states": states}


def test_every_topic_has_its_ros2_schema(recording):
    topics = recording["topics"]
    expected = {
        "/PSM1/measured_js": "sensor_msgs/msg/JointState",
        "/PSM2/measured_cp": "geometry_msgs/msg/PoseStamped",
        "/world/needle": "geometry_msgs/msg/PoseStamped",
        "/world/PSM1/tip": "geometry_msgs/msg/PoseStamped",
        "/world/PSM1/jaw": "sensor_msgs/msg/JointState",
        "/task/state": "crtk_msgs/msg/StringStamped",
        "/task/needle_estimate": "geometry_msgs/msg/PoseStamped",
        "/camera/left/image/compressed": "sensor_msgs/msg/CompressedImage",
        "/camera/right/image/compressed": "sensor_msgs/msg/CompressedImage",
    }
    for topic, schema in expected.items():
        assert topics.get(topic) == schema, (topic, topics)


def test_the_truth_the_transitions_and_the_images_decode(recording):
    first, counts = recording["first"], recording["counts"]
    q = first["/world/needle"].pose.orientation
    assert abs(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 - 1) < 1e-9
    assert first["/world/needle"].header.frame_id == "world"
    assert len(first["/PSM1/measured_js"].position) == 6
    assert counts["/world/needle"] > 1000  # one a control period (10 ms) of a 50 s throw
    states = recording["states"]
    assert any("s2" in s for s in states), states
    assert all(a != b for a, b in zip(states, states[1:])), states
    image = first["/camera/left/image/compressed"]
    assert image.format == "jpeg" and bytes(image.data[:3]) == b"\xff\xd8\xff"
    assert counts["/camera/left/image/compressed"] == counts["/camera/right/image/compressed"]
