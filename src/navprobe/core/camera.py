"""Pinhole camera model with the paper's defaults.

Camera frame (OpenGL): x right, y up, the camera looks along -z. Depth is metric
z-depth (distance along the optical axis), not ray length. Pixel (u, v) has its origin
at the top-left corner of the image; u grows right, v grows down.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from navprobe.core.geometry import Pose


@dataclass(frozen=True)
class CameraConfig:
    """An RGB-D camera mounted on the agent (defaults: the paper's Habitat setup)."""

    width: int = 960
    height: int = 540
    hfov_deg: float = 135.0
    height_m: float = 1.2  # above the agent's base, metres
    pitch_deg: float = -30.0  # negative looks down
    min_depth: float = 0.1
    max_depth: float = 5.0

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera size must be positive, got {self.width}x{self.height}")
        if not 0.0 < self.hfov_deg < 180.0:
            raise ValueError(f"camera hfov_deg must be in (0, 180), got {self.hfov_deg}")
        if not 0.0 < self.min_depth < self.max_depth:
            raise ValueError("camera depth range must satisfy 0 < min_depth < max_depth")

    @property
    def fx(self) -> float:
        """Focal length in pixels (square pixels: fy == fx)."""
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def intrinsics(self) -> np.ndarray:
        """3x3 matrix K for pixel centres at (u + 0.5, v + 0.5), image y pointing down."""
        f = self.fx
        return np.array([[f, 0.0, self.width / 2.0], [0.0, f, self.height / 2.0], [0, 0, 1.0]])

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan((self.height / 2.0) / self.fx))


def camera_to_world(pose: Pose, cam: CameraConfig, view_yaw: float = 0.0) -> np.ndarray:
    """4x4 transform from the camera frame to the world frame.

    `view_yaw` (radians) is added to the agent's yaw, as when turning in place to
    capture a panorama.
    """
    yaw = pose.yaw + view_yaw
    pitch = math.radians(cam.pitch_deg)
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    r_yaw = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    r_pitch = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    m = np.eye(4)
    m[:3, :3] = r_yaw @ r_pitch
    m[:3, 3] = pose.xyz + np.array([0.0, cam.height_m, 0.0])
    return m


def project(points: np.ndarray, intrinsics: np.ndarray, cam_to_world: np.ndarray):
    """Project world points (N, 3) into an image: pixel coordinates (N, 2) and z-depth (N,).

    Pixel coordinates are continuous, origin at the image's top-left corner (a pixel
    centre is at (u + 0.5, v + 0.5)). Depth is the distance along the optical axis;
    points behind the camera get depth <= 0 (their pixels are meaningless).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    m = np.ascontiguousarray(cam_to_world)
    world_to_cam = _inverse(m.tobytes(), m.dtype.str, m.shape)
    pc = pts @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    z = -pc[:, 2]
    safe = np.where(np.abs(z) < 1e-9, 1e-9, z)
    u = intrinsics[0, 0] * pc[:, 0] / safe + intrinsics[0, 2]
    v = -intrinsics[1, 1] * pc[:, 1] / safe + intrinsics[1, 2]
    return np.stack([u, v], axis=1), z


@functools.lru_cache(maxsize=64)
def _inverse(data: bytes, dtype: str, shape: tuple[int, ...]) -> np.ndarray:
    """`np.linalg.inv` of a matrix given by its bytes, dtype and shape, computed once per
    matrix (a decision's views are projected into again and again); read-only."""
    inv = np.linalg.inv(np.frombuffer(data, dtype).reshape(shape))
    inv.flags.writeable = False
    return inv


def backproject(depth: np.ndarray, intrinsics: np.ndarray, cam_to_world: np.ndarray,
                stride: int = 1, work: dict | None = None) -> np.ndarray:  # fmt: skip
    """World points (H', W', 3) of every `stride`-th pixel centre of a z-depth image (the
    numbers of `backproject_pixels` of those pixels; their rays are computed once per
    image size and intrinsics).

    With `work` (a dict the caller keeps), the points are written into buffers kept
    there and reused by the next call with it (the result is overwritten then): fresh
    arrays of this size cost more than the arithmetic here, as the memory of each is
    faulted in anew."""
    h, w = depth.shape
    k = intrinsics
    xr, yr = _pixel_rays(h, w, stride, float(k[0, 0]), float(k[1, 1]), float(k[0, 2]),
                         float(k[1, 2]))  # fmt: skip
    shape = (*xr.shape, 3)
    if work is None:
        pc, out = np.empty(shape), None
    else:
        if work.get("shape") != shape:
            work.update(shape=shape, pc=np.empty(shape), out=np.empty(shape))
        pc, out = work["pc"], work["out"]
    z = pc[..., 2]
    np.copyto(z, depth[::stride, ::stride])  # as depth.astype(float)
    np.multiply(xr, z, out=pc[..., 0])
    np.multiply(yr, z, out=pc[..., 1])
    np.negative(z, out=z)
    out = np.matmul(pc, cam_to_world[:3, :3].T, out=out)
    out += cam_to_world[:3, 3]
    return out


@functools.lru_cache(maxsize=8)
def _pixel_rays(h: int, w: int, stride: int, fx: float, fy: float, cx: float,
                cy: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """`backproject_pixels`' factors of z (x and y, camera frame) at every `stride`-th
    pixel centre of an (h, w) image; read-only."""
    vv, uu = np.mgrid[0:h:stride, 0:w:stride]
    xr, yr = (uu + 0.5 - cx) / fx, -(vv + 0.5 - cy) / fy
    xr.flags.writeable = yr.flags.writeable = False
    return xr, yr


def backproject_pixels(us: np.ndarray, vs: np.ndarray, z: np.ndarray, intrinsics: np.ndarray,
                       cam_to_world: np.ndarray) -> np.ndarray:  # fmt: skip
    """World points (..., 3) of pixels (us, vs) (integer indices) at z-depths `z`."""
    x = (us + 0.5 - intrinsics[0, 2]) / intrinsics[0, 0] * z
    y = -(vs + 0.5 - intrinsics[1, 2]) / intrinsics[1, 1] * z
    pc = np.stack([x, y, -z], axis=-1)
    return pc @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]
