"""`python -m navprobe_envkit.ros2 --config robot.yaml`: serve a Nav2 robot to the agent.

Run it in the robot's ROS 2 Python (rclpy and Nav2's messages importable), with this
package on PYTHONPATH. Serving was NOT RUN where this was written (no ROS 2 there; only
against a fake rclpy); reading the settings runs anywhere. Arguments after `--ros-args`
(up to a `--`) go to rclpy, e.g. `--ros-args -p use_sim_time:=true -r __ns:=/robot1`.
Ctrl-C or SIGTERM cancels the active Nav2 goal and waits for Nav2 to confirm it before
ROS shuts down, then prints what was done: exit status 0, or 1 when the stop was not
confirmed (check the robot). The authentication token comes only from the environment
variable named by `--token-env`.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from navprobe_envkit.listen_args import add_listen_arguments, token_from
from navprobe_envkit.ros2.config import RobotConfig, load_config

DEFAULT_PORT = 7100


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m navprobe_envkit.ros2")
    parser.add_argument("--config", required=True, help="YAML or JSON settings file")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one setting (repeatable)",
    )
    parser.add_argument(
        "--use-sim-time",
        action="store_true",
        help="the node's clock follows /clock (Gazebo, Isaac Sim); same as use_sim_time: true",
    )
    add_listen_arguments(
        parser, DEFAULT_PORT, "listen on a non-loopback host: keep it on a trusted network"
    )
    return parser.parse_args(argv)


def split_ros_args(argv: Sequence[str]) -> tuple[list, list]:
    """(our arguments, ROS arguments): each `--ros-args` starts ROS arguments, which run
    to a `--` or the end (rcl's rule); the ROS ones keep their `--ros-args` markers."""
    ours: list = []
    ros: list = []
    in_ros = False
    for arg in argv:
        if arg == "--ros-args":
            in_ros = True
            ros.append(arg)
        elif in_ros and arg == "--":
            in_ros = False
        else:
            (ros if in_ros else ours).append(arg)
    return ours, ros


def main(argv: Sequence[str] | None = None) -> int:
    ours, ros_args = split_ros_args(sys.argv[1:] if argv is None else argv)
    args = parse_args(ours)
    overrides = [*args.set, *(["use_sim_time=true"] if args.use_sim_time else [])]
    try:
        cfg = load_config(args.config, overrides)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    token = token_from(args)
    if token is None:
        return 2
    return serve_robot(args, cfg, ros_args, token)


def serve_robot(args: argparse.Namespace, cfg: RobotConfig, ros_args: Sequence[str],
                token: str) -> int:  # fmt: skip
    """Serve until a signal or an error, then stop the robot; the exit status: 0, 1 when
    the stop was not confirmed, 2 when the server could not listen."""
    from navprobe_envkit.ros2.node import RosSession  # needs ROS 2
    from navprobe_envkit.ros2.stopping import StopRequested, StopSignals
    from navprobe_envkit.server import serve

    with StopSignals() as signals:
        try:
            session = RosSession(cfg, ros_args)
        except StopRequested as e:
            print(f"stop: no goal sent ({e.signal_name} while starting)", file=sys.stderr)
            return 0
        status = 0
        try:
            serve(session.backend, token, host=args.host, port=args.port, unix_path=args.unix,
                  allow_remote=args.allow_remote, ready=_say_ready)  # fmt: skip
        except StopRequested as e:
            print(f"{e.signal_name}: stopping the robot", file=sys.stderr, flush=True)
        except (OSError, ValueError) as e:  # cannot listen (address in use, host refused)
            print(f"error: {e}", file=sys.stderr)
            status = 2
        finally:
            signals.hold()
            report = session.close()
            print(f"stop: {report.line}", file=sys.stderr, flush=True)
    return status if report.confirmed else 1


def _say_ready(address: object) -> None:
    print(f"serving the robot on {address}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
