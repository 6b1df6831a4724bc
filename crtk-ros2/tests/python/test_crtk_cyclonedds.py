"""`mts-crtk serve --sim PSM1` seen through an independent DDS implementation.

Eclipse Cyclone DDS (its Python binding, PyPI `cyclonedds`) with the ROS 2 type names and topic
mangling (`rt/PSM1/measured_js`, `sensor_msgs::msg::dds_::JointState_`, plain CDR as ROS 2's
rmw writes it): a small CRTK-style client (`Crtk` below, after the crtk Python client's
methods) homes the simulated PSM, streams `servo_jp`, sends `move_cp`, and checks that the
arm's measured state got there; a NaN `servo_jp` and an out-of-range `move_jp` must be refused
on `/PSM1/error` and leave the arm where it was.

`mts-crtk record` records the whole session; the last test reads the file back with the `mcap`
and `mcap-ros2-support` Python readers.

Run by scripts/test-python inside a private network namespace (root), so that DDS discovery
stays on that namespace's loopback; the server binary is `$MTS_CRTK_BIN`, the DDS domain
`$MTS_CRTK_DOMAIN`.
"""

import math
import os
import subprocess
import time
from dataclasses import dataclass, field

import pytest

cyclonedds = pytest.importorskip("cyclonedds")

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl import types  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


# --- the ROS 2 messages, with ROS 2's DDS type names -------------------------------------------
@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: types.int32 = 0
    nanosec: types.uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: types.sequence[str] = field(default_factory=list)
    position: types.sequence[types.float64] = field(default_factory=list)
    velocity: types.sequence[types.float64] = field(default_factory=list)
    effort: types.sequence[types.float64] = field(default_factory=list)


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0
    w: types.float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class OperatingState(IdlStruct, typename="crtk_msgs::msg::dds_::OperatingState_"):
    header: Header = field(default_factory=Header)
    state: str = ""
    is_homed: bool = False
    is_busy: bool = False


@dataclass
class StringStamped(IdlStruct, typename="crtk_msgs::msg::dds_::StringStamped_"):
    header: Header = field(default_factory=Header)
    string: str = ""


# plain CDR (XCDR1), reliable, the last 10: what ROS 2's rmw and the dVRK use
QOS = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.History.KeepLast(10),
    Policy.DataRepresentation(use_cdrv0_representation=True),
)


def now_stamp() -> Header:
    t = time.time()
    return Header(stamp=Time(sec=int(t), nanosec=int((t % 1) * 1e9)))


class Crtk:
    """A CRTK-style client of one arm (after the crtk Python client's method names)."""

    def __init__(self, dp: DomainParticipant, ns: str):
        def reader(name, t):
            return DataReader(dp, Topic(dp, f"rt/{ns}/{name}", t), qos=QOS)

        def writer(name, t):
            return DataWriter(dp, Topic(dp, f"rt/{ns}/{name}", t), qos=QOS)

        self.r_js = reader("measured_js", JointState)
        self.r_cp = reader("measured_cp", PoseStamped)
        self.r_state = reader("operating_state", OperatingState)
        self.r_error = reader("error", StringStamped)
        self.r_jaw = reader("jaw/measured_js", JointState)
        self.w_state = writer("state_command", StringStamped)
        self.w_servo_jp = writer("servo_jp", JointState)
        self.w_move_jp = writer("move_jp", JointState)
        self.w_move_cp = writer("move_cp", PoseStamped)
        self.last = {}
        self.errors: list[str] = []

    def poll(self):
        for key, r in (("js", self.r_js), ("cp", self.r_cp), ("state", self.r_state),
                       ("jaw", self.r_jaw)):
            for s in r.take(N=100):
                self.last[key] = s
                if key == "state":
                    self.last.setdefault("states", []).append(s)
        for s in self.r_error.take(N=100):
            self.errors.append(s.string)

    def wait(self, what, cond, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.poll()
            if cond():
                return
            time.sleep(0.005)
        raise AssertionError(f"timed out after {timeout} s waiting for {what}; errors {self.errors}; last {self.last}")

    def measured_jp(self):
        self.wait("measured_js", lambda: "js" in self.last, 10)
        return list(self.last["js"].position)

    def measured_cp(self):
        self.wait("measured_cp", lambda: "cp" in self.last, 10)
        return self.last["cp"].pose

    def state_command(self, s):
        self.w_state.write(StringStamped(header=now_stamp(), string=s))

    def servo_jp(self, q):
        self.w_servo_jp.write(JointState(header=now_stamp(), position=list(q)))

    def move_jp(self, q):
        self.w_move_jp.write(JointState(header=now_stamp(), position=list(q)))

    def move_cp(self, pose):
        self.w_move_cp.write(PoseStamped(header=now_stamp(), pose=pose))

    def ready(self):
        s = self.last.get("state")
        return s is not None and s.state == "ENABLED" and s.is_homed and not s.is_busy


def start(args, expect):
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    if expect not in line:
        p.kill()
        raise AssertionError(f"{args} did not start: {line!r} {p.stderr.read()}")
    return p


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """The server, and `mts-crtk record` recording it from the start (`recording` below)."""
    binary = os.environ.get("MTS_CRTK_BIN")
    domain = os.environ.get("MTS_CRTK_DOMAIN")
    if not binary or not domain:
        pytest.skip("MTS_CRTK_BIN / MTS_CRTK_DOMAIN not set (scripts/test-python sets them)")
    path = tmp_path_factory.mktemp("crtk") / "run.mcap"
    rec = start([binary, "record", str(path), "--arms", "PSM1", "--domain", domain,
                 "--duration-s", "120"], "recording PSM1")
    srv = start([binary, "serve", "--sim", "PSM1", "--domain", domain, "--duration-s", "120"],
                "serving /PSM1")
    yield {"domain": int(domain), "recorder": rec, "path": path}
    for p in (srv, rec):
        if p.poll() is None:
            p.terminate()
            p.wait(timeout=10)


@pytest.fixture(scope="module")
def arm(server):
    dp = DomainParticipant(server["domain"])
    c = Crtk(dp, "PSM1")
    # discovery, then the arm's state
    c.wait("operating_state", lambda: "state" in c.last, 20)
    assert c.last["state"].state == "DISABLED", c.last["state"]
    c.state_command("home")
    c.wait("homed and enabled", c.ready, 60)
    yield c


START = [0.1, -0.1, 0.12, 0.2, 0.1, -0.1]


def test_move_jp_goes_to_the_start(arm):
    arm.last.pop("states", None)
    arm.move_jp(START)
    arm.wait("busy", lambda: any(s.is_busy for s in arm.last.get("states", [])), 5)
    arm.wait("move_jp done", arm.ready, 20)
    arm.wait("measured_js at the move_jp goal",
             lambda: all(abs(a - b) < 0.005 for a, b in zip(arm.last["js"].position, START)), 5)
    assert not arm.errors, arm.errors


def test_state_is_published_with_joint_names(arm):
    arm.poll()
    js = arm.last["js"]
    assert len(js.position) == 6 and len(js.name) == 6, js
    assert js.name[0] == "outer_yaw", js.name
    assert js.header.stamp.sec > 1_600_000_000, js.header  # ROS time
    assert len(arm.last["jaw"].position) == 1


def test_servo_jp_stream_moves_the_psm(arm):
    q0 = arm.measured_jp()
    goal = [q0[0] + 0.05, q0[1] - 0.04, q0[2] + 0.01, q0[3] + 0.1, q0[4], q0[5]]
    steps = 100  # 1 s at 100 Hz, well inside the joints' speed limits
    for k in range(1, steps + 1):
        a = k / steps
        arm.servo_jp([x + a * (g - x) for x, g in zip(q0, goal)])
        time.sleep(0.01)

    def there():
        q = arm.last["js"].position
        return all(abs(a - b) < 0.005 for a, b in zip(q, goal))

    arm.wait("measured_js at the servo_jp goal", there, 5)
    assert not arm.errors, arm.errors


def test_move_cp_moves_the_tool_tip(arm):
    p0 = arm.measured_cp()
    goal = Pose(position=Point(p0.position.x + 0.01, p0.position.y - 0.005, p0.position.z),
                orientation=p0.orientation)
    arm.last.pop("states", None)
    arm.move_cp(goal)
    arm.wait("busy", lambda: any(s.is_busy for s in arm.last.get("states", [])), 5)
    arm.wait("move_cp done", arm.ready, 10)

    def there():
        p = arm.last["cp"].pose.position
        return math.dist((p.x, p.y, p.z), (goal.position.x, goal.position.y, goal.position.z)) < 5e-4

    arm.wait("measured_cp at the move_cp goal", there, 5)
    assert not arm.errors, arm.errors


def test_bad_commands_are_refused_on_the_error_topic(arm):
    q0 = arm.measured_jp()
    arm.errors.clear()
    bad = list(q0)
    bad[1] = float("nan")
    arm.servo_jp(bad)
    arm.wait("the NaN refused", lambda: any("servo_jp refused" in e for e in arm.errors), 5)
    far = list(q0)
    far[0] = 10.0  # rad: beyond the outer yaw's range
    arm.move_jp(far)
    arm.wait("the out-of-range goal refused",
             lambda: any("move_jp refused" in e and "outer_yaw" in e for e in arm.errors), 5)
    time.sleep(0.3)
    arm.poll()
    q = arm.last["js"].position
    assert all(abs(a - b) < 0.002 for a, b in zip(q, q0)), (q, q0)
    s = arm.last["state"]
    assert s.state == "ENABLED" and not s.is_busy, s


def test_the_run_was_recorded_as_mcap_that_ros2_readers_decode(arm, server):
    """The recording so far, ended by SIGTERM, read with the `mcap` / `mcap-ros2-support`
    readers (what Foxglove's ROS 2 decoding is built on): schemas, CDR, the commands sent."""
    mcap_ros2 = pytest.importorskip("mcap_ros2.reader")
    time.sleep(0.3)
    rec = server["recorder"]
    rec.terminate()
    rec.wait(timeout=10)
    out = rec.stdout.read()
    assert "/PSM1/measured_js:" in out, out
    topics = {}
    move_cp = servo = None
    errors = []
    with open(server["path"], "rb") as f:
        for m in mcap_ros2.read_ros2_messages(f):
            topics.setdefault(m.channel.topic, m.schema.name)
            if m.channel.topic == "/PSM1/move_cp":
                move_cp = m.ros_msg
            elif m.channel.topic == "/PSM1/servo_jp":
                servo = m.ros_msg
            elif m.channel.topic == "/PSM1/error":
                errors.append(m.ros_msg.string)
    assert topics["/PSM1/measured_js"] == "sensor_msgs/msg/JointState"
    assert topics["/PSM1/measured_cp"] == "geometry_msgs/msg/PoseStamped"
    assert topics["/PSM1/operating_state"] == "crtk_msgs/msg/OperatingState"
    assert topics["/PSM1/state_command"] == "crtk_msgs/msg/StringStamped"
    assert move_cp is not None and abs(move_cp.pose.orientation.w ** 2 + move_cp.pose.orientation.x ** 2
                                       + move_cp.pose.orientation.y ** 2
                                       + move_cp.pose.orientation.z ** 2 - 1) < 1e-9
    assert servo is not None and len(servo.position) == 6
    assert any("servo_jp refused" in e for e in errors), errors
