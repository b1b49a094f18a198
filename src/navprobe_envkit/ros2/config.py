"""The robot server's settings: topics, frames, safety radii, ages and time-outs.

Units: metres, seconds, radians per second; times are on the node's ROS clock (system
time, or the simulator's /clock with `use_sim_time`). Frames follow REP 105 (`map`, the robot's
base frame); the camera frame is an optical frame (x right, y down, z forward). Read
from a YAML (or JSON) file, then `KEY=VALUE` overrides from the command line.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Any, Iterable

TURN_MODES = ("auto", "spin", "velocity")
INTRINSICS = ("k", "p")
BOOLEANS = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}


@dataclass(frozen=True)
class RobotConfig:
    """Every setting with its default (see docs/robot.md)."""

    rgb_topic: str = "/camera/color/image_raw"
    depth_topic: str = "/camera/aligned_depth_to_color/image_raw"  # aligned to the RGB
    camera_info_topic: str = "/camera/color/camera_info"
    intrinsics: str = "k"  # "k" (raw images) or "p" (rectified images) of the camera_info
    map_frame: str = "map"
    # On the floor under the robot (REP 120), as the protocol's pose is; also AMCL's and
    # slam_toolbox's default base frame. A base_link above the floor lifts every pose.
    base_frame: str = "base_footprint"
    # TF is read as map -> odom (the localiser's correction) times odom -> base (odometry),
    # each at its own latest time; "" reads map -> base_frame in one lookup instead.
    odom_frame: str = "odom"
    camera_frame: str = ""  # optical frame; "" = the RGB image's header frame_id
    navigate_action: str = "navigate_to_pose"
    behavior_tree: str = ""  # "" = the bt_navigator's default tree
    spin_action: str = "spin"
    turn_with: str = "auto"  # auto: Spin when its server answers, else velocity commands
    cmd_vel_topic: str = "cmd_vel"
    max_angular_speed: float = 0.4  # rad/s, velocity turns only
    max_goal_distance: float = 5.0  # m: farther goals are refused
    max_image_age_s: float = 0.5
    max_tf_age_s: float = 0.5  # odom -> base (odometry, tens of Hz)
    max_localization_age_s: float = 3.0  # map -> odom: localisers may publish at 1-2 Hz
    turn_timeout_s: float = 20.0
    move_timeout_s: float = 50.0  # below the agent's 60 s per-op time-out
    server_wait_s: float = 5.0  # waiting for an action server or the first messages
    min_depth: float = 0.1
    max_depth: float = 5.0
    stop_radius: float = 0.3  # m: a move_to within this of its goal has reached it
    step_m: float = 0.25  # m travelled that count as one action
    turn_step_deg: float = 30.0  # degrees per turn action
    frame_every: int = 2  # actions between the RGB frames a move_to records
    poll_s: float = 0.05  # s between checks of a running goal
    max_actions: int = 500  # episode budget when the episode gives none
    use_sim_time: bool = False  # the node's clock follows /clock (Gazebo, Isaac Sim)
    cancel_wait_s: float = 5.0  # s: at shutdown, waiting for Nav2 to confirm a cancel

    def __post_init__(self) -> None:
        if self.turn_with not in TURN_MODES:
            raise ValueError(f"turn_with must be one of {', '.join(TURN_MODES)}, "
                             f"got {self.turn_with!r}")  # fmt: skip
        if self.intrinsics not in INTRINSICS:
            raise ValueError(f"intrinsics must be k or p, got {self.intrinsics!r}")
        if not 0.0 < self.min_depth < self.max_depth:
            raise ValueError("depth range must satisfy 0 < min_depth < max_depth")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, (int, float)) and not isinstance(value, bool) and value <= 0:
                raise ValueError(f"{f.name} must be positive, got {value}")


_FIELDS = {f.name: f for f in dataclasses.fields(RobotConfig)}


def config_from(values: dict[str, Any], source: str = "config") -> RobotConfig:
    """A RobotConfig from a mapping; ValueError naming `source` and the bad key."""
    unknown = sorted(set(values) - set(_FIELDS))
    if unknown:
        raise ValueError(f"{source}: unknown setting {unknown[0]!r}; known: {', '.join(_FIELDS)}")
    checked = {key: _typed(key, value, source) for key, value in values.items()}
    try:
        return RobotConfig(**checked)
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from None


def load_config(path: str, overrides: Iterable[str] = ()) -> RobotConfig:
    """The settings of a YAML or JSON file (missing keys keep their defaults), then
    `KEY=VALUE` overrides."""
    values = dict(_read(path))
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep:
            raise ValueError(f"override {item!r}: expected KEY=VALUE")
        values[key.strip()] = _parse(key.strip(), text.strip())
    return config_from(values, path)


def _read(path: str) -> dict[str, Any]:
    with open(path, encoding="utf-8") as f:
        text = f.read()
    if path.endswith(".json"):
        data = json.loads(text)
    else:
        try:
            import yaml
        except ImportError:
            raise ValueError(f"{path}: reading YAML needs PyYAML (python3-yaml); or write "
                             "the settings as a .json file") from None  # fmt: skip
        data = yaml.safe_load(text)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of settings at the top level")
    return data


def _parse(key: str, text: str) -> Any:
    """A command-line value as the setting's type (strings stay strings)."""
    default = _FIELDS[key].default if key in _FIELDS else ""
    if isinstance(default, str):
        return text
    if isinstance(default, bool):
        if text.lower() not in BOOLEANS:
            raise ValueError(f"{key}={text!r}: expected true or false")
        return BOOLEANS[text.lower()]
    try:
        return type(default)(text)
    except ValueError:
        raise ValueError(f"{key}={text!r}: expected a {type(default).__name__}") from None


def _typed(key: str, value: Any, source: str) -> Any:
    default = _FIELDS[key].default
    kind = type(default)
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if type(value) is not kind:
        raise ValueError(f"{source}: {key} must be a {kind.__name__}, got {value!r}")
    return value
