"""The ROS 2 robot backend's pure parts, without ROS: image and camera_info conversion,
TF to the Habitat frame, safety checks (with the clock they used), goal running, the
backend's bookkeeping and stopping at shutdown, driven through small fakes of its own
interfaces (not of ROS), the settings and command line, and the folder's syntax and
imports under Python 3.8. `node` and `__main__`'s serving need rclpy, tf2_ros and Nav2,
which this machine has not: test_ros2_session.py runs them against a fake rclpy."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest

from navprobe_envkit.habitat import frames
from navprobe_envkit.ros2 import actions, config, convert, safety, stopping, tf_pose
from navprobe_envkit.ros2.__main__ import split_ros_args
from navprobe_envkit.ros2.backend import EpisodeOver, MoveTracker, RobotBackend
from py38 import PY38_VENV, compiles_under_py38

FOLDER = Path(__file__).resolve().parents[1] / "src" / "navprobe_envkit" / "ros2"
PURE = ("config", "convert", "tf_pose", "safety", "actions", "backend", "stopping")


# -- frames --------------------------------------------------------------------------------
def test_map_axes_become_habitat_axes_and_back():
    assert tf_pose.map_to_habitat([1, 0, 0]) == [0, 0, -1]  # ROS forward is Habitat's -z
    assert tf_pose.map_to_habitat([0, 1, 0]) == [-1, 0, 0]  # ROS left is Habitat's -x
    assert tf_pose.map_to_habitat([0, 0, 1]) == [0, 1, 0]  # up is up
    assert np.isclose(np.linalg.det(tf_pose.MAP_TO_HABITAT), 1.0)  # a rotation
    p = [1.5, -2.0, 0.3]
    assert np.allclose(tf_pose.habitat_to_map(tf_pose.map_to_habitat(p)), p)


@pytest.mark.parametrize("yaw", [0.0, 0.8, -2.0, math.pi / 2])
def test_a_ros_yaw_is_the_same_habitat_yaw(yaw):
    pose = tf_pose.pose_record([2.0, 1.0, 0.0], tf_pose.yaw_quaternion(yaw))
    assert pose["position"] == [-1.0, 0.0, -2.0]
    assert math.isclose(math.cos(pose["yaw"] - yaw), 1.0, abs_tol=1e-12)
    ros_forward = tf_pose.map_to_habitat([math.cos(yaw), math.sin(yaw), 0.0])
    habitat_forward = [-math.sin(pose["yaw"]), 0.0, -math.cos(pose["yaw"])]
    assert np.allclose(ros_forward, habitat_forward)


def _quaternion_of(r: np.ndarray) -> tuple:
    w = math.sqrt(max(0.0, 1.0 + np.trace(r))) / 2.0
    return ((r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w),
            (r[1, 0] - r[0, 1]) / (4 * w), w)  # fmt: skip


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
def test_optical_camera_pose_matches_the_habitat_camera(yaw):
    """A camera 1.2 m up, pitched 30 degrees down, on a base at (2, 1) with `yaw`."""
    base_to_optical = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    pitch = math.radians(30.0)  # about +y in REP 103: nose down
    r_pitch = np.array([[math.cos(pitch), 0, math.sin(pitch)], [0, 1, 0],
                        [-math.sin(pitch), 0, math.cos(pitch)]])  # fmt: skip
    r_yaw = tf_pose.rotation_matrix(tf_pose.yaw_quaternion(yaw))
    rotation = _quaternion_of(r_yaw @ r_pitch @ base_to_optical)
    ours = tf_pose.camera_to_world([2.0, 1.0, 1.2], rotation)
    position = tf_pose.map_to_habitat([2.0, 1.0, 0.0])
    assert np.allclose(ours, frames.camera_to_world(position, yaw, 1.2, -30.0))


def test_transform_parts_read_a_transform_stamped():
    msg = NS(header=NS(stamp=NS(sec=12, nanosec=500_000_000)),
             transform=NS(translation=NS(x=1.0, y=2.0, z=0.0),
                          rotation=NS(x=0.0, y=0.0, z=0.0, w=1.0)))  # fmt: skip
    assert tf_pose.transform_parts(msg) == ((1.0, 2.0, 0.0), (0.0, 0.0, 0.0, 1.0), 12.5)


def _homogeneous(translation, rotation) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = tf_pose.rotation_matrix(rotation), translation
    return m


def test_map_to_odom_times_odom_to_base_composes_like_matrices():
    correction = ([2.0, 1.0, 0.0], tf_pose.yaw_quaternion(math.pi / 2))  # map -> odom
    odometry = ([1.0, 0.0, 0.0], tf_pose.yaw_quaternion(math.radians(30)))  # odom -> base
    translation, rotation = tf_pose.compose(correction, odometry)
    assert np.allclose(translation, [2.0, 2.0, 0.0])  # odom's +x is the map's +y
    assert tf_pose.ros_yaw(rotation) == pytest.approx(math.radians(120))
    rng = np.random.default_rng(5)
    for _ in range(5):
        a = (rng.normal(size=3), _unit(rng.normal(size=4)))
        b = (rng.normal(size=3), _unit(rng.normal(size=4)))
        t, q = tf_pose.compose(a, b)
        assert np.allclose(_homogeneous(t, q), _homogeneous(*a) @ _homogeneous(*b))
        assert np.linalg.norm(q) == pytest.approx(1.0)


def _unit(v: np.ndarray) -> list:
    return list(v / np.linalg.norm(v))


def test_tf_defaults_read_the_floor_frame_and_tolerate_a_slow_localiser():
    cfg = config.RobotConfig()
    assert (cfg.base_frame, cfg.odom_frame, cfg.map_frame) == ("base_footprint", "odom", "map")
    now = 100.0
    # A localiser publishing map -> odom at 1 Hz without post-dating: up to ~1 s old.
    safety.check_fresh("TF map -> odom", now - 1.1, now, cfg.max_localization_age_s)
    with pytest.raises(safety.StaleData):  # the odometry limit would refuse it
        safety.check_fresh("TF map -> odom", now - 1.1, now, cfg.max_tf_age_s)
    # AMCL and slam_toolbox stamp map -> odom ahead of time: a negative age is fresh.
    safety.check_fresh("TF map -> odom", now + 0.9, now, cfg.max_localization_age_s)
    with pytest.raises(safety.StaleData, match=r"TF map -> odom is 3.50 s old"):  # dead
        safety.check_fresh("TF map -> odom", now - 3.5, now, cfg.max_localization_age_s)
    with pytest.raises(safety.StaleData, match=r"TF odom -> base_footprint is 0.60 s old"):
        safety.check_fresh("TF odom -> base_footprint", now - 0.6, now, cfg.max_tf_age_s)
    assert config.config_from({"odom_frame": ""}).odom_frame == ""  # one map -> base lookup


# -- images --------------------------------------------------------------------------------
def _image(pixels: np.ndarray, encoding: str, pad: int = 0, big: bool = False) -> NS:
    h, w = pixels.shape[:2]
    dtype = pixels.dtype.newbyteorder(">" if big else "<")
    rows = pixels.astype(dtype).reshape(h, -1).view(np.uint8)
    rows = np.hstack([rows, np.full((h, pad), 0xAB, np.uint8)])
    return NS(height=h, width=w, encoding=encoding, is_bigendian=int(big),
              step=rows.shape[1], data=rows.tobytes())  # fmt: skip


RGB = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "rgba8", "bgra8"])
def test_colour_encodings_with_padded_rows_become_rgb(encoding):
    pixels = RGB[..., ::-1] if encoding.startswith("bgr") else RGB
    if encoding.endswith("a8"):
        pixels = np.concatenate([pixels, np.full((4, 5, 1), 255, np.uint8)], axis=2)
    rgb = convert.rgb_image(_image(np.ascontiguousarray(pixels), encoding, pad=3))
    assert rgb.dtype == np.uint8 and rgb.shape == (4, 5, 3) and rgb.flags.c_contiguous
    assert np.array_equal(rgb, RGB)


def test_mono8_becomes_grey_rgb_and_depth_encodings_are_not_colour():
    grey = convert.rgb_image(_image(RGB[..., :1].copy(), "mono8", pad=1))
    assert np.array_equal(grey, np.repeat(RGB[..., :1], 3, axis=2))
    with pytest.raises(ValueError, match="colour image must be"):
        convert.rgb_image(_image(np.zeros((2, 2, 1), np.uint16), "16UC1"))


@pytest.mark.parametrize("big", [False, True])
def test_16uc1_millimetres_either_endian_become_clipped_metres(big):
    mm = np.array([[0, 50, 1500], [2250, 7000, 100]], dtype=np.uint16)[..., None]
    depth = convert.depth_image(_image(mm, "16UC1", pad=2, big=big), 0.1, 5.0)
    assert depth.dtype == np.float32 and depth.shape == (2, 3)
    assert np.allclose(depth, [[0.1, 0.1, 1.5], [2.25, 5.0, 0.1]])  # 0 = no reading


def test_32fc1_metres_with_rep117_special_values():
    m = np.array([[np.nan, np.inf, -np.inf, 2.5]], dtype=np.float32)[..., None]
    depth = convert.depth_image(_image(m, "32FC1", big=True), 0.1, 5.0)
    assert np.allclose(depth, [[0.1, 5.0, 0.1, 2.5]])


def test_bad_images_are_one_line_errors():
    with pytest.raises(ValueError, match="encoding 'yuv422' is not supported"):
        convert.image_array(NS(encoding="yuv422", height=1, width=1, step=2, is_bigendian=0,
                               data=b"00"))  # fmt: skip
    short = _image(RGB, "rgb8")
    short.data = short.data[:-1]
    with pytest.raises(ValueError, match=r"needs rows of 15 bytes, 60 in all; got step 15, 59"):
        convert.rgb_image(short)
    with pytest.raises(ValueError, match="16UC1 \\(mm\\) or 32FC1"):
        convert.depth_image(_image(RGB, "rgb8"), 0.1, 5.0)


def _info(k, p=None, size=(640, 480)) -> NS:
    return NS(width=size[0], height=size[1], k=k, p=p or [0.0] * 12)


def test_camera_info_intrinsics_move_the_principal_point_half_a_pixel():
    k = [500.0, 0.0, 319.5, 0.0, 510.0, 239.5, 0.0, 0.0, 1.0]
    p = [400.0, 0.0, 320.0, 0.0, 0.0, 400.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    assert np.allclose(convert.intrinsics(_info(k, p), (640, 480)),
                       [[500, 0, 320], [0, 510, 240], [0, 0, 1]])  # fmt: skip
    assert np.allclose(convert.intrinsics(_info(k, p), (640, 480), "p"),
                       [[400, 0, 320.5], [0, 400, 240.5], [0, 0, 1]])  # fmt: skip


def test_camera_info_of_another_size_or_uncalibrated_is_refused():
    k = [500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="camera_info is 640x480 but the image is 320x240"):
        convert.intrinsics(_info(k), (320, 240))
    with pytest.raises(ValueError, match="K has no focal length"):
        convert.intrinsics(_info([0.0] * 9), (640, 480))


def test_view_record_needs_depth_aligned_with_the_rgb():
    rgb, depth = np.zeros((4, 5, 3), np.uint8), np.ones((4, 5), np.float32)
    view = convert.view_record(rgb, depth, np.eye(3), np.eye(4).tolist(), 0.1, 5.0)
    assert view["cam_to_world"].dtype == np.float64 and view["segmentation"] is None
    with pytest.raises(ValueError, match="aligned to the colour camera"):
        convert.view_record(rgb, np.ones((2, 5), np.float32), np.eye(3), np.eye(4), 0.1, 5.0)


# -- safety --------------------------------------------------------------------------------
class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


def test_goals_beyond_the_radius_are_refused_with_the_distance():
    assert safety.check_goal([0, 0, 0], [3.0, 1.0, 4.0], 5.0) == 5.0  # height ignored
    with pytest.raises(safety.GoalRefused, match=r"is 6.00 m from the robot, beyond .* 5 m"):
        safety.check_goal([0, 0, 0], [0.0, 0.0, -6.0], 5.0)
    with pytest.raises(ValueError, match="not a finite point"):
        safety.check_goal([0, 0, 0], [math.nan, 0.0, 0.0], 5.0)


def test_stale_or_missing_data_is_a_clear_error():
    safety.check_fresh("rgb image", 9.8, 10.0, 0.5)
    with pytest.raises(safety.StaleData, match=r"rgb image is 1.20 s old \(at most 0.5 s"):
        safety.check_fresh("rgb image", 8.8, 10.0, 0.5)
    with pytest.raises(safety.StaleData, match="no TF map -> base_link received yet"):
        safety.check_fresh("TF map -> base_link", None, 10.0, 0.5)


def test_a_wall_vs_sim_time_age_names_the_clock_and_the_flag():
    wall, sim = 1.7e9, 120.0
    # Gazebo stamps (sim time) read on the system clock: 1.7e9 s old.
    with pytest.raises(safety.StaleData) as e:
        safety.check_fresh("rgb image", sim, wall, 0.5)
    assert "by the node's system clock" in str(e.value) and "--use-sim-time" in str(e.value)
    # An ordinary stale frame does not suggest sim time.
    with pytest.raises(safety.StaleData, match="system clock: check that it is still"):
        safety.check_fresh("rgb image", wall - 2.0, wall, 0.5)
    # On sim time: fresh by the sim clock, stale by it, and wall stamps far ahead of it.
    safety.check_fresh("rgb image", sim - 0.2, sim, 0.5, sim_time=True)
    with pytest.raises(safety.StaleData, match=r"1.00 s old .* by the node's sim time \(/clock\)"):
        safety.check_fresh("rgb image", sim - 1.0, sim, 0.5, sim_time=True)
    with pytest.raises(safety.StaleData, match=r"ahead of the node's sim time.*drop --use-sim"):
        safety.check_fresh("rgb image", wall, sim, 0.5, sim_time=True)


def test_deadline_on_an_injected_clock():
    clock = FakeClock()
    deadline = safety.Deadline(2.0, clock)
    clock.sleep(1.5)
    assert not deadline.expired() and deadline.remaining() == pytest.approx(0.5)
    clock.sleep(0.5)
    assert deadline.expired()


# -- goals ---------------------------------------------------------------------------------
class FakePort:
    """An action server seen through `actions.GoalPort`: ends `after` polls with `end`."""

    def __init__(self, end: str = actions.SUCCEEDED, after: int = 3, accept: bool = True):
        self.end, self.after, self.accept = end, after, accept
        self.goals: list = []
        self.cancels = 0
        self.polls = 0

    def ready(self, timeout_s: float) -> bool:
        return True

    def send(self, goal: dict) -> bool:
        self.goals.append(goal)
        self.polls = 0
        return self.accept

    def status(self) -> str:
        self.polls += 1
        if self.cancels:
            return actions.CANCELED
        return self.end if self.polls > self.after else actions.ACTIVE

    def cancel(self) -> None:
        self.cancels += 1


def _runner(clock: FakeClock) -> actions.GoalRunner:
    return actions.GoalRunner(clock, clock.sleep, poll_s=0.1)


def test_a_goal_runs_to_its_end_and_rejection_is_reported():
    clock = FakeClock()
    port = FakePort(actions.ABORTED, after=3)
    assert _runner(clock).run(port, {"x": 1}, 10.0) == actions.ABORTED
    assert port.cancels == 0 and clock.t == pytest.approx(100.3)
    assert _runner(clock).run(FakePort(accept=False), {}, 10.0) == actions.REJECTED


def test_a_goal_past_its_deadline_or_told_to_stop_is_cancelled():
    clock = FakeClock()
    slow = FakePort(after=1000)
    assert _runner(clock).run(slow, {}, 1.0) == actions.TIMED_OUT
    assert slow.cancels == 1 and 101.0 <= clock.t < 101.2  # one poll past the deadline
    polls = iter([True, True, False])
    stopped = FakePort(after=1000)
    assert _runner(clock).run(stopped, {}, 60.0, lambda: next(polls)) == actions.STOPPED
    assert stopped.cancels == 1


def test_ctrl_c_while_a_goal_runs_cancels_it_before_propagating():
    clock = FakeClock()

    def interrupt(_s: float) -> None:
        raise KeyboardInterrupt

    port = FakePort(after=1000)
    runner = actions.GoalRunner(clock, interrupt)
    with pytest.raises(KeyboardInterrupt):
        runner.run(port, {}, 60.0)
    assert port.cancels == 1 and runner.cancel() is False  # nothing left running


def test_spin_sends_a_relative_turn_with_its_time_allowance():
    port = FakePort()
    assert actions.spin(_runner(FakeClock()), port, -math.pi / 6, 20.0) == actions.SUCCEEDED
    assert port.goals == [{"target_yaw": -math.pi / 6, "time_allowance_s": 20.0}]


class Turntable:
    """A base that turns at the commanded rate while time passes."""

    def __init__(self, clock: FakeClock, yaw: float = 3.0) -> None:
        self.clock, self.yaw, self.rate, self.commands = clock, yaw, 0.0, []

    def send(self, angular_z: float) -> None:
        self.rate = angular_z
        self.commands.append(angular_z)

    def sleep(self, s: float) -> None:
        self.clock.sleep(s)
        self.yaw = actions.wrap_angle(self.yaw + self.rate * s)


def test_velocity_turn_is_bounded_crosses_pi_and_ends_stopped():
    clock = FakeClock()
    table = Turntable(clock)
    status = actions.velocity_turn(table, lambda: table.yaw, math.pi / 2, 0.4,
                                   safety.Deadline(30.0, clock), table.sleep, 0.05)  # fmt: skip
    assert status == actions.SUCCEEDED and table.commands[-1] == 0.0
    assert max(abs(c) for c in table.commands) <= 0.4
    turned = actions.wrap_angle(table.yaw - 3.0)
    assert abs(turned - math.pi / 2) <= actions.YAW_TOLERANCE + 0.4 * 0.05


def test_velocity_turn_times_out_and_still_stops():
    clock = FakeClock()
    stuck = Turntable(clock)
    stuck.sleep = clock.sleep  # the base does not move
    status = actions.velocity_turn(stuck, lambda: stuck.yaw, 1.0, 0.4,
                                   safety.Deadline(2.0, clock), clock.sleep, 0.1)  # fmt: skip
    assert status == actions.TIMED_OUT and stuck.commands[-1] == 0.0


# -- backend -------------------------------------------------------------------------------
class FakeRobot:
    """The backend's `Robot` interface: a base driving straight towards Nav2 goals."""

    def __init__(self, clock: FakeClock, speed: float = 0.5, spin: bool = True) -> None:
        self.clock, self.speed = clock, speed
        self.xy, self.heading = np.zeros(2), 0.0  # map frame
        self.navigate, self.spin, self.velocity = FakeNav(self), FakePort() if spin else None, None

    def pose(self) -> dict:
        q = tf_pose.yaw_quaternion(self.heading)
        return tf_pose.pose_record([self.xy[0], self.xy[1], 0.0], q)

    def rgb(self) -> np.ndarray:
        return np.full((2, 2, 3), int(self.clock.t) % 256, np.uint8)

    def view(self) -> dict:
        return convert.view_record(self.rgb(), np.ones((2, 2), np.float32), np.eye(3),
                                   np.eye(4), 0.1, 5.0)  # fmt: skip


class FakeNav(FakePort):
    def __init__(self, robot: FakeRobot) -> None:
        super().__init__()
        self.robot = robot

    def status(self) -> str:
        if self.cancels:
            return actions.CANCELED
        goal = np.array([self.goals[-1]["x"], self.goals[-1]["y"]])
        gap = goal - self.robot.xy
        if np.linalg.norm(gap) < 1e-9:
            return actions.SUCCEEDED
        step = self.robot.speed * 0.1
        self.robot.xy = (
            goal
            if np.linalg.norm(gap) <= step
            else self.robot.xy + gap / np.linalg.norm(gap) * step
        )
        return actions.ACTIVE


def _backend(clock: FakeClock, robot: FakeRobot, **settings) -> RobotBackend:
    cfg = config.RobotConfig(poll_s=0.1, **settings)
    return RobotBackend(robot, cfg, clock=clock, sleep=clock.sleep)


EPISODE = {"kind": "objectnav", "max_actions": 20}


def test_reset_starts_where_the_robot_stands_and_turns_whole_steps_with_spin():
    clock = FakeClock()
    robot = FakeRobot(clock)
    backend = _backend(clock, robot)
    obs = backend.reset(EPISODE)
    assert obs["pose"] == {"position": [0.0, 0.0, 0.0], "yaw": 0.0} and obs["actions_used"] == 0
    obs = backend.turn(70.0)  # rounds to two 30-degree actions
    assert robot.spin.goals[-1]["target_yaw"] == pytest.approx(math.radians(60.0))
    assert obs["actions_used"] == 2 and not obs["done"]


def test_move_to_drives_with_navigate_to_pose_and_counts_a_step_per_quarter_metre():
    clock = FakeClock()
    robot = FakeRobot(clock)
    backend = _backend(clock, robot)
    backend.reset(EPISODE)
    move = backend.move_to([0.0, 0.0, -1.1], 10)  # 1.1 m straight ahead (map +x)
    goal = robot.navigate.goals[-1]
    assert goal["x"] == pytest.approx(1.1) and goal["y"] == pytest.approx(0.0)
    assert goal["yaw"] == pytest.approx(0.0)
    assert move["reached"] and not move["truncated"] and move["actions"] == 5  # 4 steps + rest
    assert move["path"][-1]["position"] == pytest.approx([0.0, 0.0, -1.1])
    assert [f["pose"] for f in move["frames"]] == [move["path"][1], move["path"][3]]
    assert backend.metrics()["path_length"] == pytest.approx(1.1)


def test_move_to_refuses_far_goals_and_the_budget_truncates_a_move():
    clock = FakeClock()
    robot = FakeRobot(clock)
    backend = _backend(clock, robot, max_goal_distance=2.0)
    backend.reset({"kind": "vln", "max_actions": 3})
    with pytest.raises(safety.GoalRefused, match="beyond the safety radius"):
        backend.move_to([0.0, 0.0, -2.5], 10)
    assert robot.navigate.goals == []
    move = backend.move_to([-1.5, 0.0, 0.0], 10)  # 1.5 m to the robot's left: 6 steps
    assert move["actions"] == 3 and move["truncated"] and move["done"] and not move["reached"]
    assert robot.navigate.cancels == 1 and robot.xy[1] == pytest.approx(0.75, abs=0.06)


def test_a_move_past_its_deadline_is_cancelled_and_a_clear_error():
    clock = FakeClock()
    robot = FakeRobot(clock, speed=0.01)
    backend = _backend(clock, robot, move_timeout_s=2.0)
    backend.reset(EPISODE)
    with pytest.raises(safety.ActionTimeout, match="move_timeout_s = 2 s; goal cancelled"):
        backend.move_to([0.0, 0.0, -1.0], 10)
    assert robot.navigate.cancels == 1


def test_stop_ends_the_episode_and_metrics_say_there_is_no_evaluator():
    clock = FakeClock()
    backend = _backend(clock, FakeRobot(clock))
    backend.reset({"kind": "vln"})
    backend.stop()
    assert backend.observe()["actions_used"] == 1 and backend.observe()["done"]
    with pytest.raises(EpisodeOver):
        backend.turn(30.0)
    metrics = backend.metrics()
    assert metrics["evaluator"] == 0.0 and math.isnan(metrics["success"])
    assert set(metrics) >= {"ne", "spl", "ndtw", "path_length", "duration_s"}


def test_turns_without_spin_use_velocity_and_actions_need_a_reset():
    clock = FakeClock()
    robot = FakeRobot(clock, spin=False)
    table = Turntable(clock, yaw=0.0)
    robot.velocity = table
    robot.pose = lambda: {"position": [0.0, 0.0, 0.0], "yaw": table.yaw}
    backend = RobotBackend(robot, config.RobotConfig(), clock=clock, sleep=table.sleep)
    with pytest.raises(ValueError, match="call reset"):
        backend.turn(30.0)
    backend.reset(EPISODE)
    backend.turn(-30.0)
    assert table.yaw == pytest.approx(-math.pi / 6, abs=actions.YAW_TOLERANCE + 0.03)


def test_move_tracker_caps_actions_and_counts_a_remainder():
    start = {"position": [0.0, 0.0, 0.0], "yaw": 0.0}
    tracker = MoveTracker(start, 0.25, 2, 1, lambda: np.zeros((1, 1, 3), np.uint8))
    assert tracker.update({"position": [0.2, 0.0, 0.0], "yaw": 0.0})
    assert not tracker.update({"position": [0.6, 0.0, 0.0], "yaw": 0.0})
    assert tracker.actions == 2 and len(tracker.frames) == 2
    short = MoveTracker(start, 0.25, 5, 2, lambda: np.zeros((1, 1, 3), np.uint8))
    short.finish({"position": [0.1, 0.0, 0.0], "yaw": 0.0})
    assert short.actions == 1 and short.frames == []


# -- stopping at shutdown ------------------------------------------------------------------
class FakeGoal:
    """`stopping.Cancellable`: a goal that ends `confirm_after` polls after its cancel
    (never if None); `accept_after` polls before its server accepts it."""

    def __init__(self, events: list, active: bool = True, confirm_after: int | None = 2,
                 refuse: bool = False, accept_after: int = 0) -> None:  # fmt: skip
        self.name, self.events, self.running = "navigate_to_pose", events, active
        self.confirm_after, self.refuse, self.accept_after = confirm_after, refuse, accept_after
        self.cancelled, self.polls = False, 0

    def active(self) -> bool:
        self.polls += 1
        if self.cancelled and self.confirm_after is not None and not self.refuse:
            self.confirm_after -= 1
            if self.confirm_after < 0 and self.running:
                self.running = False
                self.events.append("ended canceled")
        return self.running

    def cancel(self) -> None:
        if self.polls <= self.accept_after or self.cancelled:
            return  # not accepted yet, or already asked
        self.cancelled = True
        self.events.append("cancel")

    def refused(self) -> bool:
        return self.refuse and self.cancelled

    def status(self) -> str:
        return actions.ACTIVE if self.running else actions.CANCELED


class ZeroVelocity:
    def __init__(self, events: list) -> None:
        self.events = events

    def send(self, angular_z: float) -> None:
        self.events.append(f"velocity {angular_z:g}")


def _stop(goals, velocity=None, timeout_s=5.0):
    clock = FakeClock()
    return stopping.stop_robot(goals, velocity, timeout_s, clock, clock.sleep), clock


def test_stop_cancels_waits_for_the_end_then_zeroes_the_velocity():
    events: list = []
    report, _ = _stop([FakeGoal(events)], ZeroVelocity(events))
    assert events == ["cancel", "ended canceled", "velocity 0"]
    assert report.confirmed
    assert report.line == ("goal cancelled, confirmed (navigate_to_pose ended canceled); zero "
                           "velocity sent")  # fmt: skip
    report, _ = _stop([FakeGoal(events, active=False)])
    assert report == stopping.StopReport("no goal active", True)


def test_a_goal_still_being_accepted_is_cancelled_once_accepted():
    events: list = []
    goal = FakeGoal(events, accept_after=3)
    report, _ = _stop([goal])
    assert report.confirmed and events == ["cancel", "ended canceled"] and goal.polls > 3


def test_stop_reports_a_cancel_never_confirmed_or_refused():
    events: list = []
    report, clock = _stop([FakeGoal(events, confirm_after=None)], timeout_s=5.0)
    assert not report.confirmed and 105.0 <= clock.t < 105.1  # waited the 5 s, no more
    assert report.line == ("cancel not confirmed within 5 s (navigate_to_pose still active): "
                           "check the robot")  # fmt: skip
    report, clock = _stop([FakeGoal(events, refuse=True)], ZeroVelocity(events))
    assert not report.confirmed and clock.t < 100.1 and events[-1] == "velocity 0"
    assert report.line == ("navigate_to_pose refused the cancel; zero velocity sent: check "
                           "the robot")  # fmt: skip


def test_the_first_signal_unwinds_later_ones_never_interrupt_the_stop(capsys):
    before = signal.getsignal(signal.SIGINT)
    with stopping.StopSignals() as signals:
        with pytest.raises(stopping.StopRequested) as e:
            signal.raise_signal(signal.SIGTERM)
        assert e.value.signal_name == "SIGTERM" and isinstance(e.value, KeyboardInterrupt)
        signal.raise_signal(signal.SIGINT)  # while stopping: a line, no exception
        assert signals.received == ["SIGTERM", "SIGINT"]
    assert "SIGINT: already stopping the robot" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is before
    with stopping.StopSignals() as signals:
        signals.hold()  # stopping for another reason: even the first signal is only noted
        signal.raise_signal(signal.SIGINT)
    assert signals.received == ["SIGINT"]


def test_a_signal_while_a_goal_is_sent_waits_until_its_future_is_kept():
    kept = []
    with stopping.StopSignals(), pytest.raises(stopping.StopRequested), stopping.uninterrupted():
        signal.raise_signal(signal.SIGINT)  # between sending and keeping the future
        kept.append("future")
    assert kept == ["future"]


def test_ros_arguments_are_split_off_for_rclpy():
    argv = ["--config", "r.yaml", "--ros-args", "-p", "use_sim_time:=true", "-r", "__ns:=/r1",
            "--", "--port", "7101", "--ros-args", "--log-level", "debug"]  # fmt: skip
    ours, ros = split_ros_args(argv)
    assert ours == ["--config", "r.yaml", "--port", "7101"]
    assert ros == ["--ros-args", "-p", "use_sim_time:=true", "-r", "__ns:=/r1",
                   "--ros-args", "--log-level", "debug"]  # fmt: skip
    assert split_ros_args(["--config", "r.yaml"]) == (["--config", "r.yaml"], [])


# -- settings ------------------------------------------------------------------------------
def test_settings_from_yaml_with_overrides(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text("rgb_topic: /front/rgb\nmax_goal_distance: 3\nturn_with: velocity\n")
    cfg = config.load_config(str(path), ["max_image_age_s=1.5", "base_frame=base_footprint"])
    assert cfg.rgb_topic == "/front/rgb" and cfg.max_goal_distance == 3.0
    assert cfg.turn_with == "velocity" and cfg.max_image_age_s == 1.5
    assert cfg.base_frame == "base_footprint" and cfg.map_frame == "map"


def test_sim_time_is_a_setting_and_a_boolean_override(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text("use_sim_time: true\n")
    assert config.load_config(str(path)).use_sim_time is True
    path.write_text("{}")
    cfg = config.load_config(str(path))
    assert cfg.use_sim_time is False and cfg.cancel_wait_s == 5.0
    assert config.load_config(str(path), ["use_sim_time=false"]).use_sim_time is False
    assert config.load_config(str(path), ["use_sim_time=True"]).use_sim_time is True
    with pytest.raises(ValueError, match="use_sim_time='sim': expected true or false"):
        config.load_config(str(path), ["use_sim_time=sim"])
    path.write_text("use_sim_time: 1\n")
    with pytest.raises(ValueError, match="use_sim_time must be a bool"):
        config.load_config(str(path))


def test_bad_settings_are_one_line_errors_naming_the_file(tmp_path):
    path = tmp_path / "robot.json"
    path.write_text('{"rgb_topik": "/x"}')
    with pytest.raises(ValueError, match=r"robot.json: unknown setting 'rgb_topik'"):
        config.load_config(str(path))
    path.write_text('{"max_goal_distance": "far"}')
    with pytest.raises(ValueError, match="max_goal_distance must be a float"):
        config.load_config(str(path))
    path.write_text("{}")
    with pytest.raises(ValueError, match="turn_with must be one of auto, spin, velocity"):
        config.load_config(str(path), ["turn_with=teleport"])
    with pytest.raises(ValueError, match="move_timeout_s must be positive"):
        config.load_config(str(path), ["move_timeout_s=0"])


# -- Python 3.8 ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(p.name for p in FOLDER.glob("*.py")))
def test_every_file_parses_as_python_3_8(name, tmp_path):
    compiles_under_py38(FOLDER / name, tmp_path)


def test_pure_modules_import_and_run_under_python_3_8():
    if not PY38_VENV.exists():
        pytest.skip(f"no Python 3.8 environment with numpy at {PY38_VENV}")
    code = (
        "import sys; sys.path.insert(0, 'src')\n"
        + "".join(f"import navprobe_envkit.ros2.{m}\n" for m in PURE)
        + "from navprobe_envkit.ros2 import tf_pose\n"
        "print(tf_pose.map_to_habitat([1, 0, 0]))\n"
        "print('rclpy' in sys.modules)\n"
        "print(tf_pose.compose(([1, 0, 0], [0, 0, 0, 1]), ([0, 2, 0], [0, 0, 0, 1]))[0])\n"
    )
    root = FOLDER.parents[2]
    out = subprocess.run(
        [str(PY38_VENV), "-c", code], cwd=root, check=True, capture_output=True, text=True
    )
    assert out.stdout.split("\n")[:3] == ["[0.0, 0.0, -1.0]", "False", "[1.0, 2.0, 0.0]"]


def test_main_refuses_bad_settings_and_a_missing_token_before_touching_ros(
    tmp_path, capsys, monkeypatch
):
    from navprobe_envkit.ros2.__main__ import main

    path = tmp_path / "robot.json"
    path.write_text('{"max_goal_distance": -1}')
    assert main(["--config", str(path)]) == 2
    assert capsys.readouterr().err.strip().endswith("max_goal_distance must be positive, got -1.0")
    path.write_text("{}")
    monkeypatch.delenv("NAVPROBE_ENV_TOKEN", raising=False)
    assert main(["--config", str(path)]) == 2
    assert "NAVPROBE_ENV_TOKEN" in capsys.readouterr().err
    assert "rclpy" not in sys.modules
