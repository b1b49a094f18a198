"""The ROS 2 side of the robot backend: an rclpy node behind `backend.Robot`.

NEEDS a ROS 2 installation (rclpy, tf2_ros, sensor_msgs, geometry_msgs, action_msgs,
nav2_msgs) and a running Nav2 stack; NOT RUN on the machine it was written on (no ROS 2
there). The pure modules it calls (`convert`, `tf_pose`, `safety`, `actions`, `backend`,
`stopping`) are tested; this module only against a fake rclpy (tests/test_ros2_session.py).
Imported only when serving (`python -m navprobe_envkit.ros2`).

It subscribes to the RGB, depth and camera_info topics (sensor-data QoS), keeps a TF
buffer, and holds action clients for Nav2's NavigateToPose (goal: ``pose``, a
PoseStamped in the map frame, and ``behavior_tree``) and Spin (``target_yaw``, a
relative turn in radians, and ``time_allowance``, a Duration); without a Spin server it
turns with Twist messages on ``cmd_vel_topic``. A MultiThreadedExecutor spins in a
background thread while the server's thread waits on the futures. rclpy starts without
its signal handlers and the node's clock is sim time with `use_sim_time` (see
`stopping` and `sim_time_overrides`).
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, Callable, Sequence

import numpy as np
import rclpy
import rclpy.duration
import rclpy.time
import tf2_ros
from action_msgs.msg import GoalStatus
from action_msgs.srv import CancelGoal
from geometry_msgs.msg import PoseStamped, Twist
from nav2_msgs.action import NavigateToPose, Spin
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

from navprobe_envkit.ros2 import actions, convert, tf_pose
from navprobe_envkit.ros2.backend import ActionFailed, RobotBackend
from navprobe_envkit.ros2.config import RobotConfig
from navprobe_envkit.ros2.safety import ActionTimeout, StaleData, check_fresh
from navprobe_envkit.ros2.stopping import StopReport, stop_robot, uninterrupted

try:  # Humble and later
    from rclpy.signals import SignalHandlerOptions
except ImportError:  # older rclpy: no way to start it without its signal handlers
    SignalHandlerOptions = None

STATUS = {GoalStatus.STATUS_SUCCEEDED: actions.SUCCEEDED,
          GoalStatus.STATUS_CANCELED: actions.CANCELED,
          GoalStatus.STATUS_ABORTED: actions.ABORTED}  # fmt: skip
TF_TIMEOUT_S = 0.2
USE_SIM_TIME = "use_sim_time"


def wait_for(future: Any, timeout_s: float, what: str) -> Any:
    """The result of an rclpy future completed by the executor thread; ActionTimeout."""
    end = time.monotonic() + timeout_s
    while not future.done():
        if time.monotonic() > end:
            raise ActionTimeout(f"no answer to the {what} within {timeout_s:g} s")
        time.sleep(0.01)
    return future.result()


class ActionPort:
    """`actions.GoalPort` and `stopping.Cancellable` over an rclpy ActionClient; `to_msg`
    builds the goal message. A goal whose acceptance was not waited for (Ctrl-C while
    sending) is still seen, and cancelled, once its server answers."""

    def __init__(self, node: Node, action_type: Any, name: str,
                 to_msg: Callable[[dict], Any], wait_s: float) -> None:  # fmt: skip
        self.client = ActionClient(node, action_type, name)
        self.name, self.to_msg, self.wait_s = name, to_msg, wait_s
        self._sent: Any = None  # future of the last goal's handle
        self._result: Any = None  # future of its result, once accepted
        self._cancel: Any = None  # future of its cancel response, once asked

    def ready(self, timeout_s: float) -> bool:
        return bool(self.client.wait_for_server(timeout_sec=timeout_s))

    def send(self, goal: dict) -> bool:
        if not self.ready(self.wait_s):
            raise ActionFailed(f"no {self.name!r} action server answered within "
                               f"{self.wait_s:g} s: is Nav2 running?")  # fmt: skip
        self._result = self._cancel = None
        with uninterrupted():  # a goal sent is always kept track of, even on Ctrl-C
            self._sent = self.client.send_goal_async(self.to_msg(goal))
        try:
            wait_for(self._sent, self.wait_s, f"{self.name} goal")
        except BaseException:  # no answer in time, or Ctrl-C: cancel it if it is accepted
            self._sent.add_done_callback(_cancel_if_accepted)
            raise
        return self._accepted() is not None

    def status(self) -> str:
        if self._result is None or not self._result.done():
            return actions.ACTIVE
        return STATUS.get(self._result.result().status, actions.ABORTED)

    def active(self) -> bool:
        sent = self._sent
        if sent is None:
            return False
        if not sent.done():
            return True  # the server has not answered yet: it may accept
        return self._accepted() is not None and not self._result.done()

    def cancel(self) -> None:
        handle = self._accepted()
        if self._cancel is None and handle is not None and not self._result.done():
            self._cancel = handle.cancel_goal_async()

    def refused(self) -> bool:
        future = self._cancel
        if future is None or not future.done() or future.exception() is not None:
            return False
        return future.result().return_code == CancelGoal.Response.ERROR_REJECTED

    def _accepted(self) -> Any:
        """The last goal's handle once its server has accepted it (asking for its result
        then), else None."""
        sent = self._sent
        if sent is None or not sent.done() or sent.exception() is not None:
            return None
        handle = sent.result()
        if not handle.accepted:
            return None
        if self._result is None:
            self._result = handle.get_result_async()
        return handle


def _cancel_if_accepted(sent: Any) -> None:
    """Done-callback of a goal nobody waits for any more: cancel it if it was accepted."""
    if sent.exception() is None and sent.result().accepted:
        sent.result().cancel_goal_async()


class VelocityPublisher:
    """`actions.VelocityPort` publishing Twist (angular.z, rad/s) on a topic."""

    def __init__(self, node: Node, topic: str) -> None:
        self.publisher = node.create_publisher(Twist, topic, 10)

    def send(self, angular_z: float) -> None:
        msg = Twist()
        msg.angular.z = float(angular_z)
        self.publisher.publish(msg)


class RosRobot(Node):
    """`backend.Robot` of a Nav2 robot: camera topics, TF, NavigateToPose, Spin."""

    def __init__(self, cfg: RobotConfig) -> None:
        super().__init__("navprobe_env_server", parameter_overrides=sim_time_overrides(cfg))
        self.cfg = cfg
        # What the node's clock follows: the setting, or `--ros-args -p use_sim_time:=true`.
        self.sim_time = bool(self.get_parameter(USE_SIM_TIME).value)
        self._lock = threading.Lock()
        self._latest: dict = {}
        for key, kind, topic in (("rgb", Image, cfg.rgb_topic), ("depth", Image, cfg.depth_topic),
                                 ("info", CameraInfo, cfg.camera_info_topic)):  # fmt: skip
            self.create_subscription(kind, topic, self._keeper(key), qos_profile_sensor_data)
        self.tf_buffer = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer, self)
        self.navigate = ActionPort(self, NavigateToPose, cfg.navigate_action, self._navigate_msg,
                                   cfg.server_wait_s)  # fmt: skip
        self.spin: ActionPort | None = None
        self.velocity: VelocityPublisher | None = None

    def choose_turning(self) -> None:
        """Spin or velocity commands, as `turn_with` says (auto: Spin if it answers)."""
        cfg = self.cfg
        if cfg.turn_with != "velocity":
            spin = ActionPort(self, Spin, cfg.spin_action, self._spin_msg, cfg.server_wait_s)
            if cfg.turn_with == "spin" or spin.ready(cfg.server_wait_s):
                self.spin = spin
                return
            self.get_logger().warning(f"no {cfg.spin_action!r} server: turning with "
                                      f"{cfg.cmd_vel_topic}")  # fmt: skip
        self.velocity = VelocityPublisher(self, cfg.cmd_vel_topic)

    # -- backend.Robot -----------------------------------------------------------------
    def pose(self) -> dict:
        translation, rotation = self._transform(self.cfg.base_frame, rclpy.time.Time())
        return tf_pose.pose_record(translation, rotation)

    def rgb(self) -> np.ndarray:
        return convert.rgb_image(self._fresh("rgb", "rgb image"))

    def view(self) -> dict:
        cfg = self.cfg
        rgb_msg = self._fresh("rgb", "rgb image")
        depth_msg = self._fresh("depth", "depth image")
        info = self._message("info", "camera_info")
        rgb = convert.rgb_image(rgb_msg)
        depth = convert.depth_image(depth_msg, cfg.min_depth, cfg.max_depth)
        matrix = convert.intrinsics(info, (rgb.shape[1], rgb.shape[0]), cfg.intrinsics)
        frame = cfg.camera_frame or rgb_msg.header.frame_id
        at = rclpy.time.Time.from_msg(rgb_msg.header.stamp)
        translation, rotation = self._transform(frame, at, check_age=False)
        c2w = tf_pose.camera_to_world(translation, rotation)
        return convert.view_record(rgb, depth, matrix, c2w, cfg.min_depth, cfg.max_depth)

    # -- internals -----------------------------------------------------------------------
    def _keeper(self, key: str) -> Callable[[Any], None]:
        def keep(msg: Any) -> None:
            with self._lock:
                self._latest[key] = msg

        return keep

    def _message(self, key: str, what: str) -> Any:
        with self._lock:
            msg = self._latest.get(key)
        if msg is None:
            raise StaleData(f"no {what} received yet: check that it is published")
        return msg

    def _fresh(self, key: str, what: str) -> Any:
        msg = self._message(key, what)
        check_fresh(what, tf_pose.stamp_seconds(msg.header.stamp), self._now(),
                    self.cfg.max_image_age_s, self.sim_time)  # fmt: skip
        return msg

    def _now(self) -> float:
        """Seconds on the node's clock (sim time under use_sim_time); StaleData while sim
        time has had no /clock message (rclpy's clock reads 0 until then)."""
        nanoseconds = self.get_clock().now().nanoseconds
        if self.sim_time and nanoseconds == 0:
            raise StaleData("no /clock received yet (use_sim_time is on): check that the "
                            "simulator publishes /clock")  # fmt: skip
        return nanoseconds * 1e-9

    def _transform(self, frame: str, at: Any, check_age: bool = True) -> tuple:
        """(translation, rotation) of `frame` in the map frame; StaleData.

        With an `odom_frame`: the localiser's latest map -> odom (at most
        `max_localization_age_s` old; it may be published at 1-2 Hz, and AMCL and
        slam_toolbox stamp it ahead of time) times odom -> `frame` at `at` (latest: at
        most `max_tf_age_s` old when `check_age`). One map -> `frame` lookup would give
        the chain's latest common time, up to a slow localiser's period in the past,
        and could not be read at a newer image stamp at all."""
        cfg = self.cfg
        age = cfg.max_tf_age_s if check_age else None
        if not cfg.odom_frame:
            return self._lookup(cfg.map_frame, frame, at, age)
        local = self._lookup(cfg.odom_frame, frame, at, age)
        correction = self._lookup(cfg.map_frame, cfg.odom_frame, rclpy.time.Time(),
                                  cfg.max_localization_age_s)  # fmt: skip
        return tf_pose.compose(correction, local)

    def _lookup(self, parent: str, child: str, at: Any, max_age_s: float | None) -> tuple:
        """(translation, rotation) of TF `parent` -> `child` at `at`, its age checked
        against `max_age_s` unless None; StaleData."""
        what = f"TF {parent} -> {child}"
        try:
            msg = self.tf_buffer.lookup_transform(
                parent, child, at, timeout=rclpy.duration.Duration(seconds=TF_TIMEOUT_S)
            )
        except tf2_ros.TransformException as e:
            raise StaleData(f"{what} is not available ({type(e).__name__}: {e})") from None
        translation, rotation, stamp = tf_pose.transform_parts(msg)
        if max_age_s is not None:
            check_fresh(what, stamp, self._now(), max_age_s, self.sim_time)
        return translation, rotation

    def _navigate_msg(self, goal: dict) -> Any:
        msg = NavigateToPose.Goal()
        pose = PoseStamped()
        pose.header.frame_id = self.cfg.map_frame
        pose.header.stamp = self.get_clock().now().to_msg()
        pose.pose.position.x, pose.pose.position.y = goal["x"], goal["y"]
        q = tf_pose.yaw_quaternion(goal["yaw"])
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = q
        msg.pose, msg.behavior_tree = pose, self.cfg.behavior_tree
        return msg

    def _spin_msg(self, goal: dict) -> Any:
        msg = Spin.Goal()
        msg.target_yaw = float(goal["target_yaw"])
        msg.time_allowance = rclpy.duration.Duration(seconds=goal["time_allowance_s"]).to_msg()
        return msg


def sim_time_overrides(cfg: RobotConfig) -> list:
    """The node's parameter overrides: use_sim_time only when set, since an override
    would also beat `--ros-args -p use_sim_time:=...`."""
    return [Parameter(USE_SIM_TIME, Parameter.Type.BOOL, True)] if cfg.use_sim_time else []


def init_rclpy(ros_args: Sequence[str]) -> None:
    """rclpy.init with the command line's ROS arguments (those after `--ros-args`) and
    without rclpy's signal handlers, which would shut ROS down on Ctrl-C before a goal's
    cancellation is confirmed (`stopping` handles SIGINT and SIGTERM instead)."""
    args = [sys.argv[0], *ros_args]
    if SignalHandlerOptions is None:
        print("note: this rclpy has no SignalHandlerOptions (older than Humble): it keeps its "
              "own signal handling, which may end ROS before a cancel is confirmed; use "
              "Humble or later", file=sys.stderr)  # fmt: skip
        rclpy.init(args=args)
    else:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)


class RosSession:
    """rclpy, the node and its executor thread, and the backend over them."""

    def __init__(self, cfg: RobotConfig, ros_args: Sequence[str] = ()) -> None:
        self.cfg = cfg
        init_rclpy(ros_args)
        try:
            self.robot = RosRobot(cfg)
            self.executor = MultiThreadedExecutor()
            self.executor.add_node(self.robot)
            self._thread = threading.Thread(target=self.executor.spin, daemon=True)
            self._thread.start()
            self.robot.choose_turning()
        except BaseException:  # Ctrl-C or a failure while starting: no goal was sent
            rclpy.try_shutdown()
            raise
        self.backend = RobotBackend(self.robot, cfg)

    def close(self) -> StopReport:
        """Stop the robot (`stopping.stop_robot`, the executor still answering), then
        leave ROS."""
        robot = self.robot
        goals = [port for port in (robot.navigate, robot.spin) if port is not None]
        report = stop_robot(goals, robot.velocity, self.cfg.cancel_wait_s)
        robot.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown()
        return report
