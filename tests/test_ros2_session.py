"""The robot server's rclpy side (`node`, `__main__`) against a fake rclpy, no ROS here.

The fake module tree (rclpy, tf2_ros and the message packages) is injected through
sys.modules. It plays what these tests need of rclpy as its humble and jazzy sources
read: `rclpy.init(args=..., signal_handler_options=...)`, node parameters where
constructor overrides beat `--ros-args -p`, a node clock that follows /clock under
use_sim_time (reading 0 until the first /clock), action clients whose goal handles
answer `cancel_goal_async()` and whose result futures an executor thread completes.
Checked: rclpy starts without its signal handlers and with the ROS arguments;
use_sim_time reaches the node; age checks read the node's clock; a real SIGINT or
SIGTERM to a server process (a subprocess, its `serve` replaced by one driving a move)
cancels the Nav2 goal and waits for Nav2's end of it before ROS shuts down, or says
when it never came. Not checked: real rclpy, DDS, Nav2 or a robot.
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import ModuleType
from types import SimpleNamespace as NS

import pytest

from navprobe_envkit.ros2 import config, safety

ROOT = Path(__file__).resolve().parents[1]
GOAL_STATUS = {"succeeded": 4, "canceled": 5, "aborted": 6}
ERROR_NONE, ERROR_REJECTED = 0, 1
ACCEPTED_LINE = "fake: goal accepted"


class World:
    """What the fake ROS graph does, and the events seen in order."""

    def __init__(self) -> None:
        self.events: list = []
        self.global_params: dict = {}  # from --ros-args -p NAME:=VALUE
        self.sim_now_s = 0.0  # the latest /clock; 0 = none received
        self.accept = True
        self.answer_goals = True  # False: send_goal_async never answers until `accept_late`
        self.end_after_cancel_s: float | None = 0.2  # None: Nav2 never ends the goal
        self.reject_cancel = False
        self.say_accepted = False  # print ACCEPTED_LINE (for a parent process)
        self.subscriptions: dict = {}
        self.pending: list = []  # (due time, future, value, event)
        self.unanswered: list = []
        self.lock = threading.Lock()

    def now(self) -> float:
        """The node's clock: /clock under sim time, else the system clock (seconds)."""
        return self.sim_now_s if self.node.sim_time else time.time()

    def note(self, *event: object) -> None:
        with self.lock:
            self.events.append(list(event))

    def later(self, delay_s: float, future: Future, value: object, event: list) -> None:
        with self.lock:
            self.pending.append((time.monotonic() + delay_s, future, value, event))

    def tick(self) -> None:
        """Complete what is due (the executor thread calls this)."""
        now = time.monotonic()
        with self.lock:
            due = [p for p in self.pending if p[0] <= now]
            self.pending = [p for p in self.pending if p[0] > now]
        for _, future, value, event in due:
            self.note(*event)
            future.set_result(value)


class Future:
    """rclpy.task.Future as `node` uses it."""

    def __init__(self) -> None:
        self._done, self._value, self._callbacks = False, None, []

    def done(self) -> bool:
        return self._done

    def result(self) -> object:
        return self._value

    def exception(self) -> None:
        return None

    def set_result(self, value: object) -> None:
        self._value, self._done = value, True
        for callback in self._callbacks:
            callback(self)

    def add_done_callback(self, callback) -> None:
        if self._done:
            callback(self)
        else:
            self._callbacks.append(callback)


def fake_modules(world: World) -> dict[str, ModuleType]:
    """The fake rclpy, tf2_ros and message modules, by name."""
    mods = {name: ModuleType(name) for name in (
        "rclpy", "rclpy.duration", "rclpy.time", "rclpy.action", "rclpy.executors",
        "rclpy.node", "rclpy.qos", "rclpy.parameter", "rclpy.signals", "tf2_ros",
        "action_msgs", "action_msgs.msg", "action_msgs.srv", "geometry_msgs",
        "geometry_msgs.msg", "nav2_msgs", "nav2_msgs.action", "sensor_msgs",
        "sensor_msgs.msg")}  # fmt: skip
    for name, module in mods.items():  # `import rclpy.time` binds rclpy.time
        parent, _, child = name.rpartition(".")
        if parent:
            setattr(mods[parent], child, module)

    def init(*, args=None, context=None, domain_id=None, signal_handler_options=None):
        world.note("init", list(args or []), getattr(signal_handler_options, "name", None))
        tokens = list(args or [])
        for i, token in enumerate(tokens[:-1]):
            if token == "-p":
                name, _, value = tokens[i + 1].partition(":=")
                world.global_params[name] = {"true": True, "false": False}.get(value, value)

    rclpy = mods["rclpy"]
    rclpy.init = init
    rclpy.try_shutdown = lambda: world.note("shutdown")

    class SignalHandlerOptions:
        NO, ALL = NS(name="NO"), NS(name="ALL")

    mods["rclpy.signals"].SignalHandlerOptions = SignalHandlerOptions

    class Parameter:
        Type = NS(BOOL="BOOL")

        def __init__(self, name, type_=None, value=None):
            self.name, self.type_, self.value = name, type_, value

    mods["rclpy.parameter"].Parameter = Parameter

    class Time:
        def __init__(self, seconds=0.0, nanoseconds=0):
            self.nanoseconds = int(seconds * 1e9) + int(nanoseconds)

        @staticmethod
        def from_msg(stamp):
            return Time(nanoseconds=stamp.sec * 10**9 + stamp.nanosec)

        def to_msg(self):
            return NS(sec=self.nanoseconds // 10**9, nanosec=self.nanoseconds % 10**9)

    mods["rclpy.time"].Time = Time
    mods["rclpy.duration"].Duration = lambda seconds=0.0: NS(to_msg=lambda: seconds)
    mods["rclpy.qos"].qos_profile_sensor_data = "sensor_data"

    class Node:
        def __init__(self, name, *, parameter_overrides=None):
            overrides = [[p.name, p.type_, p.value] for p in parameter_overrides or []]
            world.note("node", name, overrides)
            self._params = {**world.global_params, **{p[0]: p[2] for p in overrides}}
            world.node = self

        def get_parameter(self, name):
            return NS(value=self._params.get(name, False))

        def get_clock(self):
            sim = self._params.get("use_sim_time", False)
            return NS(now=lambda: Time(seconds=world.sim_now_s if sim else time.time()))

        def create_subscription(self, kind, topic, callback, qos):
            world.subscriptions[topic] = callback

        def create_publisher(self, kind, topic, depth):
            return NS(publish=lambda msg: world.note("publish", topic, msg.angular.z))

        def get_logger(self):
            return NS(warning=lambda text: world.note("warning", text))

        def destroy_node(self):
            world.note("destroy_node")

    mods["rclpy.node"].Node = Node

    class GoalHandle:
        def __init__(self, name):
            self.name, self.accepted, self.result = name, world.accept, Future()

        def get_result_async(self):
            return self.result

        def cancel_goal_async(self):
            world.note("cancel", self.name)
            code = ERROR_REJECTED if world.reject_cancel else ERROR_NONE
            response = Future()
            response.set_result(NS(return_code=code))
            if world.end_after_cancel_s is not None and not world.reject_cancel:
                ended = NS(status=GOAL_STATUS["canceled"])
                world.later(world.end_after_cancel_s, self.result, ended, ["ended canceled"])
            return response

    class ActionClient:
        def __init__(self, node, kind, name):
            self.name = name

        def wait_for_server(self, timeout_sec=None):
            return True

        def send_goal_async(self, msg):
            world.note("send_goal", self.name)
            future = Future()
            if not world.answer_goals:
                world.unanswered.append((future, GoalHandle(self.name)))
                return future
            future.set_result(GoalHandle(self.name))
            if world.say_accepted:
                print(ACCEPTED_LINE, flush=True)
            return future

    mods["rclpy.action"].ActionClient = ActionClient

    class MultiThreadedExecutor:
        def __init__(self):
            self._stop = threading.Event()

        def add_node(self, node):
            pass

        def spin(self):
            while not self._stop.is_set():
                world.tick()
                time.sleep(0.005)

        def shutdown(self):
            world.note("executor_shutdown")
            self._stop.set()

    mods["rclpy.executors"].MultiThreadedExecutor = MultiThreadedExecutor

    class Buffer:
        def lookup_transform(self, parent, child, at, timeout=None):
            stamp = Time(seconds=world.now())
            return NS(header=NS(stamp=stamp.to_msg()),
                      transform=NS(translation=NS(x=0.0, y=0.0, z=0.0),
                                   rotation=NS(x=0.0, y=0.0, z=0.0, w=1.0)))  # fmt: skip

    tf2 = mods["tf2_ros"]
    tf2.Buffer, tf2.TransformListener = Buffer, lambda buffer, node: None
    tf2.TransformException = type("TransformException", (Exception,), {})
    status = NS(**{f"STATUS_{k.upper()}": v for k, v in GOAL_STATUS.items()})
    mods["action_msgs.msg"].GoalStatus = status
    mods["action_msgs.srv"].CancelGoal = NS(Response=NS(ERROR_REJECTED=ERROR_REJECTED))

    def message():
        pose = NS(position=NS(x=0.0, y=0.0, z=0.0), orientation=NS(x=0.0, y=0.0, z=0.0, w=1.0))
        return NS(header=NS(frame_id="", stamp=None), pose=pose)

    mods["geometry_msgs.msg"].PoseStamped = message
    mods["geometry_msgs.msg"].Twist = lambda: NS(angular=NS(z=None))
    goal = NS(Goal=lambda: NS(pose=None, behavior_tree="", target_yaw=0.0, time_allowance=0))
    mods["nav2_msgs.action"].NavigateToPose = mods["nav2_msgs.action"].Spin = goal
    mods["sensor_msgs.msg"].Image, mods["sensor_msgs.msg"].CameraInfo = "Image", "CameraInfo"
    return mods


def publish_camera(world: World, stamp_s: float) -> None:
    """A 2x2 RGB-D frame and its camera_info on the default topics, stamped `stamp_s`."""
    stamp = NS(sec=int(stamp_s), nanosec=int((stamp_s % 1) * 1e9))
    header = NS(stamp=stamp, frame_id="camera_optical")
    cfg = config.RobotConfig()
    world.subscriptions[cfg.rgb_topic](NS(header=header, height=2, width=2, encoding="rgb8",
                                          is_bigendian=0, step=6, data=bytes(12)))  # fmt: skip
    depth = (b"\x00\x00\x80\x3f") * 4  # 1.0 m, little-endian float32
    world.subscriptions[cfg.depth_topic](NS(header=header, height=2, width=2, encoding="32FC1",
                                            is_bigendian=0, step=8, data=depth))  # fmt: skip
    world.subscriptions[cfg.camera_info_topic](
        NS(header=header, width=2, height=2, k=[2.0, 0, 0.5, 0, 2.0, 0.5, 0, 0, 1], p=[0.0] * 12)
    )


def install(world: World) -> ModuleType:
    """Put the fake modules into sys.modules and import `node` freshly over them."""
    sys.modules.update(fake_modules(world))
    sys.modules.pop("navprobe_envkit.ros2.node", None)
    return importlib.import_module("navprobe_envkit.ros2.node")


@pytest.fixture
def ros(monkeypatch):
    """(world, node module) with the fakes in sys.modules, all removed afterwards."""
    world = World()
    for name in fake_modules(world):
        monkeypatch.delitem(sys.modules, name, raising=False)
    monkeypatch.delitem(sys.modules, "navprobe_envkit.ros2.node", raising=False)
    node = install(world)
    yield world, node
    for name in [*fake_modules(world), "navprobe_envkit.ros2.node"]:
        sys.modules.pop(name, None)
    import navprobe_envkit.ros2 as package

    package.__dict__.pop("node", None)


def events(world: World, *kinds: str) -> list:
    return [e for e in world.events if e[0] in kinds]


ORDERLY_STOP = ["send_goal", "cancel", "ended canceled", "destroy_node", "executor_shutdown",
                "shutdown"]  # fmt: skip


def since_send(seen: list) -> list:
    """The kinds of the events from the first goal sent on."""
    kinds = [e[0] for e in seen]
    return kinds[kinds.index("send_goal") :]


# -- in this process: start, clock, stop without a signal ---------------------------------
def test_rclpy_starts_without_its_signal_handlers_and_with_the_ros_args(ros):
    world, node = ros
    session = node.RosSession(config.RobotConfig(), ["--ros-args", "-r", "__ns:=/robot1"])
    (init,) = events(world, "init")
    assert init[1][1:] == ["--ros-args", "-r", "__ns:=/robot1"] and init[2] == "NO"
    report = session.close()
    assert report.line == "no goal active" and report.confirmed
    assert world.events[-3:] == [["destroy_node"], ["executor_shutdown"], ["shutdown"]]


@pytest.mark.parametrize(
    ("use_sim_time", "ros_args", "override", "sim"),
    [
        (True, [], [["use_sim_time", "BOOL", True]], True),
        (False, ["--ros-args", "-p", "use_sim_time:=true"], [], True),  # not overridden
        (False, [], [], False),
    ],
)
def test_use_sim_time_reaches_the_node(ros, use_sim_time, ros_args, override, sim):
    world, node = ros
    session = node.RosSession(config.RobotConfig(use_sim_time=use_sim_time), ros_args)
    (created,) = events(world, "node")
    assert created[2] == override and session.robot.sim_time is sim
    session.close()


def test_the_age_check_reads_the_node_clock_under_sim_time(ros):
    world, node = ros
    session = node.RosSession(config.RobotConfig(use_sim_time=True))
    robot = session.robot
    publish_camera(world, 119.8)
    with pytest.raises(safety.StaleData, match="no /clock received yet"):
        robot.rgb()
    world.sim_now_s = 120.0  # the simulator's /clock
    assert robot.rgb().shape == (2, 2, 3) and robot.view()["depth"][0, 0] == 1.0
    world.sim_now_s = 121.0
    with pytest.raises(safety.StaleData, match=r"1.20 s old .* sim time \(/clock\)"):
        robot.rgb()
    session.close()


def test_without_sim_time_sim_stamps_are_refused_naming_the_flag(ros):
    world, node = ros
    session = node.RosSession(config.RobotConfig())
    publish_camera(world, 119.8)  # a simulator's stamp, read on the system clock
    with pytest.raises(safety.StaleData) as e:
        session.robot.view()
    assert "by the node's system clock" in str(e.value) and "--use-sim-time" in str(e.value)
    session.close()


def test_close_cancels_an_active_goal_and_waits_for_nav2_before_shutting_down(ros):
    world, node = ros
    session = node.RosSession(config.RobotConfig())
    assert session.robot.navigate.send({"x": 1.0, "y": 0.0, "yaw": 0.0})
    report = session.close()
    assert report.confirmed
    assert report.line == "goal cancelled, confirmed (navigate_to_pose ended canceled)"
    assert since_send(world.events) == ORDERLY_STOP


def test_a_refused_cancel_and_the_velocity_path_are_reported(ros):
    world, node = ros
    world.reject_cancel = True
    session = node.RosSession(config.RobotConfig(turn_with="velocity"))
    session.robot.navigate.send({"x": 1.0, "y": 0.0, "yaw": 0.0})
    report = session.close()
    assert not report.confirmed
    assert report.line == ("navigate_to_pose refused the cancel; zero velocity sent: check "
                           "the robot")  # fmt: skip
    kinds = [e[:3] if e[0] == "publish" else e[0] for e in world.events]
    assert kinds[-5:] == ["cancel", ["publish", "cmd_vel", 0.0], "destroy_node",
                          "executor_shutdown", "shutdown"]  # fmt: skip


def test_a_goal_accepted_after_its_sender_gave_up_is_cancelled(ros):
    world, node = ros
    world.answer_goals = False
    session = node.RosSession(config.RobotConfig(server_wait_s=0.05))
    with pytest.raises(safety.ActionTimeout, match="no answer to the navigate_to_pose goal"):
        session.robot.navigate.send({"x": 1.0, "y": 0.0, "yaw": 0.0})
    future, handle = world.unanswered.pop()
    future.set_result(handle)  # Nav2 accepts it after all
    assert events(world, "cancel") == [["cancel", "navigate_to_pose"]]
    assert session.close().confirmed


# -- a server process and a real signal ----------------------------------------------------
def child(argv: list[str], end_after_cancel_s: float | None) -> int:
    """Run in a subprocess: the server's `main` over the fakes, its `serve` replaced by one
    that starts an episode and drives a move until a signal; prints the events as JSON."""
    world = World()
    world.say_accepted, world.end_after_cancel_s = True, end_after_cancel_s
    world.sim_now_s = 1000.0  # /clock, if the server runs on sim time
    install(world)
    import navprobe_envkit.server as server
    from navprobe_envkit.ros2.__main__ import main

    def serve(backend, token, ready=None, **_listen):
        ready("fake")
        publish_camera(world, world.now())
        backend.reset({"kind": "vln"})
        backend.move_to([0.0, 0.0, -1.0], 10)  # the fake Nav2 never arrives: until a signal

    server.serve = serve
    try:
        return main(argv)
    finally:
        print("EVENTS " + json.dumps(world.events), flush=True)


def run_child(tmp_path: Path, sig: int, end_after_cancel_s: float | None, *extra: str):
    """(exit status, stderr, events) of a server process sent `sig` while it moves."""
    settings = tmp_path / "robot.json"
    settings.write_text("{}")
    argv = ["--config", str(settings), *extra]
    code = (f"import sys; sys.path[:0] = ['src', 'tests']; import test_ros2_session as t; "
            f"sys.exit(t.child({argv!r}, {end_after_cancel_s!r}))")  # fmt: skip
    env = {**os.environ, "NAVPROBE_ENV_TOKEN": "t"}
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    try:
        for line in proc.stdout:
            if line.strip() == ACCEPTED_LINE:
                break
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    lines = [x for x in out.splitlines() if x.startswith("EVENTS ")]
    assert lines, err
    return proc.returncode, err, json.loads(lines[0][len("EVENTS ") :])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_cancels_the_goal_and_waits_for_nav2_before_shutdown(tmp_path, sig):
    status, err, seen = run_child(tmp_path, sig, 0.3, "--use-sim-time", "--ros-args",
                                  "-r", "__ns:=/robot1")  # fmt: skip
    name = signal.Signals(sig).name
    assert status == 0, err
    init, created = seen[0], seen[1]  # argparse left the ROS arguments to rclpy
    assert init[1][1:] == ["--ros-args", "-r", "__ns:=/robot1"] and init[2] == "NO"
    assert created[2] == [["use_sim_time", "BOOL", True]]
    assert f"{name}: stopping the robot" in err
    assert "stop: goal cancelled, confirmed (navigate_to_pose ended canceled)" in err
    assert since_send(seen) == ORDERLY_STOP


def test_a_cancel_never_confirmed_is_reported_after_the_wait(tmp_path):
    start = time.monotonic()
    status, err, seen = run_child(tmp_path, signal.SIGINT, None, "--set", "cancel_wait_s=0.5")
    assert status == 1 and time.monotonic() - start >= 0.5, (status, err, seen)
    assert ("stop: cancel not confirmed within 0.5 s (navigate_to_pose still active): check the "
            "robot") in err  # fmt: skip
    assert since_send(seen) == ["send_goal", "cancel", *ORDERLY_STOP[3:]]  # no end came
