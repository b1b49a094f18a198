"""`python -m navprobe_envkit.habitat`: serve a Habitat benchmark split, or check the install.

Serving NEEDS habitat-sim and habitat-lab; it is tested on the CPU (`--gpu -1`) with
habitat-sim 0.3.3 and habitat-lab 0.3.3 on built-in houses exported as Habitat scenes, not
on a GPU nor on Matterport3D/HM3D scenes. `--check-install` runs anywhere. The
authentication token comes only from the environment variable named by `--token-env`.
Log lines (habitat-lab's and the server's, at `--log-level`) go to stderr.
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Sequence

from navprobe_envkit.habitat import check_install
from navprobe_envkit.habitat.config import BENCHMARKS
from navprobe_envkit.listen_args import add_listen_arguments, token_from


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m navprobe_envkit.habitat")
    parser.add_argument(
        "--config",
        choices=sorted(BENCHMARKS),
        required=True,
        help="benchmark: r2r (R2R-CE), rxr (RxR-CE) or objectnav (HM3D v2)",
    )
    parser.add_argument(
        "--split",
        default=None,
        help="episode split (default val_unseen for VLN, val for ObjectNav)",
    )
    parser.add_argument("--data-root", default=".", help="directory holding data/ (default .)")
    add_listen_arguments(
        parser, 0, "listen on a non-loopback host (anyone reaching it may try tokens)"
    )
    parser.add_argument(
        "--gpu",
        type=int,
        default=0,
        help="GPU device id for habitat-sim; -1 renders on the CPU (Mesa's EGL, slow)",
    )
    parser.add_argument(
        "--no-semantic",
        action="store_true",
        help="no semantic camera: views carry no segmentation (the sensor detector cannot "
        "run; the agent needs --detector yolo-world)",
    )
    parser.add_argument(
        "--log-level",
        default="info",
        choices=["debug", "info", "warning", "error"],
        help="log messages from this level on (stderr)",
    )
    parser.add_argument(
        "--exact-dtw",
        action="store_true",
        help="nDTW by exact DTW instead of fastdtw (VLN-CE's and the default)",
    )
    parser.add_argument(
        "--check-install",
        action="store_true",
        help="report what is present and what is missing, then exit",
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    kind = BENCHMARKS[args.config].kind
    split = args.split or ("val" if kind == "objectnav" else "val_unseen")
    logging.basicConfig(
        level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    if args.check_install:
        checks = check_install.run_checks(
            args.data_root, [args.config], split, exact_dtw=args.exact_dtw, gpu_device_id=args.gpu
        )
        print(check_install.report(checks))
        return 0 if all(c.ok for c in checks) else 1
    token = token_from(args)
    if token is None:
        return 2
    from navprobe_envkit.habitat.backend import HabitatBackend  # needs habitat
    from navprobe_envkit.server import serve

    backend = HabitatBackend(
        args.config,
        split,
        args.data_root,
        gpu_device_id=args.gpu,
        exact_dtw=args.exact_dtw,
        semantic=not args.no_semantic,
    )
    serve(
        backend,
        token,
        host=args.host,
        port=args.port,
        unix_path=args.unix,
        allow_remote=args.allow_remote,
        ready=lambda address: print(f"serving {args.config} {split} on {address}", flush=True),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
