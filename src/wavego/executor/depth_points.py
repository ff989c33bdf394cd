"""Obstacle points from the depth image: what a planar LiDAR cannot see.

The LiDAR scans one horizontal plane, so it misses floor obstacles below it (a step slab)
and bars above it (a low barrier). The clearance check therefore also sweeps the footprint
against points from the depth camera: each pixel is back-projected with the camera mount of
`RobotSpec.camera`, the measured body height, roll and pitch, and kept when its height above
the floor lies between what the current mode steps over (`ModeLimits.max_step`) and the top
of the body (plus a margin). A crouched robot thus ignores a bar above it, a walking one the
slab it steps onto, a wheeled one neither. Computed once per depth frame (cached by stamp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wavego.errors import ConfigError
from wavego.executor._kernels import depth_points
from wavego.robot_spec import RobotSpec
from wavego.types import F64, Observation


@dataclass(frozen=True)
class DepthConfig:
    """Which depth pixels become obstacle points."""

    max_range: float = 2.5  # m along the optical axis: farther pixels are too noisy for height
    min_height: float = 0.04  # m above the floor: below this a pixel is floor (noise margin)
    head_margin: float = 0.05  # m above the body top still counted (standing up, bumps)
    stride: int = 2  # use every stride-th row and column (cost; 64 px → 32 × 32 points)

    def __post_init__(self) -> None:
        if not (self.max_range > 0 and self.min_height >= 0 and self.head_margin >= 0):
            raise ConfigError("depth", self, "ranges must be positive, heights >= 0")
        if self.stride < 1:
            raise ConfigError("stride", self.stride, "must be >= 1")


@dataclass(frozen=True, eq=False)
class DepthPoints:
    """Obstacle points in the body frame at the depth frame's capture (x forward, y left)."""

    stamp: float
    px: F64
    py: F64


class DepthObstacles:
    """Turns an observation's depth image into obstacle points for its current mode."""

    def __init__(self, robot: RobotSpec, config: DepthConfig) -> None:
        self._robot = robot
        self._cfg = config
        self._rays: tuple[tuple[int, int], F64, F64, F64] | None = None  # (shape, ax, ay, az)
        self._last: tuple[tuple[float, str, float], DepthPoints] | None = None

    def points(self, obs: Observation) -> DepthPoints:
        """The obstacle points of ``obs`` (cached by depth stamp, mode and body height)."""
        key = (obs.rgbd_stamp, str(obs.mode), round(obs.proprio.body_height, 3))
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        pts = self._compute(obs)
        self._last = (key, pts)
        return pts

    def _pixel_rays(self, shape: tuple[int, int]) -> tuple[F64, F64, F64]:
        """Per sampled pixel, the body-frame point per metre of z-depth (mount pitch only)."""
        if self._rays is None or self._rays[0] != shape:
            h, w = shape
            s = self._cfg.stride
            f = (w / 2.0) / math.tan(math.radians(self._robot.camera.hfov_deg) / 2.0)
            cols = (np.arange(0, w, s) + 0.5 - w / 2.0) / f  # u: right
            rows = (np.arange(0, h, s) + 0.5 - h / 2.0) / f  # v: down
            u, v = (a.ravel() for a in np.meshgrid(cols, rows))
            p = math.radians(self._robot.camera.pitch_deg)
            # camera frame (x forward, y left, z up) = (1, -u, -v) per metre, pitched down
            ax = math.cos(p) - math.sin(p) * v
            az = -math.sin(p) - math.cos(p) * v
            self._rays = (shape, ax, -u, az)
        return self._rays[1], self._rays[2], self._rays[3]

    def _compute(self, obs: Observation) -> DepthPoints:
        cfg, robot = self._cfg, self._robot
        prop = obs.proprio
        ox, oy, oz = robot.camera.offset
        low = max(cfg.min_height, robot.limits[obs.mode].max_step)
        high = prop.body_height + robot.body_top + cfg.head_margin
        rays = self._pixel_rays(obs.depth.shape)
        fast = depth_points(obs.depth, cfg.stride, rays, oz + prop.body_height,
                            (prop.pitch, prop.roll), (low, high), cfg.max_range, (ox, oy))
        if fast is not None:
            return DepthPoints(obs.rgbd_stamp, fast[0], fast[1])
        return self._compute_numpy(obs)

    def _compute_numpy(self, obs: Observation) -> DepthPoints:
        """The reference: what the compiled loop returns, bit for bit."""
        cfg, robot = self._cfg, self._robot
        z = obs.depth[:: cfg.stride, :: cfg.stride].ravel()  # z-depth, metres
        ax, ay, az = self._pixel_rays(obs.depth.shape)
        ox, oy, oz = robot.camera.offset
        x = z * ax  # (P,) body frame, from the camera
        y = z * ay
        prop = obs.proprio
        # height above the floor; the body's own pitch and roll to first order (small tilts)
        height = z * az + (oz + prop.body_height) - prop.pitch * x + prop.roll * y
        limits = robot.limits[obs.mode]
        low = max(cfg.min_height, limits.max_step)
        high = prop.body_height + robot.body_top + cfg.head_margin
        keep = (height > low) & (height < high) & (z < cfg.max_range)
        return DepthPoints(obs.rgbd_stamp, x[keep] + ox, y[keep] + oy)
