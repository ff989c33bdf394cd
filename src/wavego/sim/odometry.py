"""Dead-reckoning odometry with drift: what a robot without GPS knows of where it is.

A real wheel-legged robot integrates wheel/leg odometry and a gyro; its estimate drifts. Route
memory (`wavego.route`) localises on a prior traversal from this estimate alone, so the
simulator must not hand out the true pose under another name. The model, per controller tick,
from the robot's *true* planar motion over the tick (body-frame displacement ``(f, l)`` and
yaw change ``dψ``, distance ``ds = |(f, l)|``, tick length ``dt``):

    f' = (1 + k) f + σ_t √ds · n₁          l' = (1 + k) l + σ_t √ds · n₂
    dψ' = dψ + h · ds + b · dt + σ_ψ √dt · n₃

with per-episode systematic errors drawn once (`OdometryErrors.draw`): a distance scale error
``k`` (wheel radius / stride miscalibration), a heading drift ``h`` per metre travelled
(slip that turns the estimate while driving) and a gyro bias ``b`` (rad/s, also while
standing); ``n₁..₃`` are standard normals drawn every tick, moving or not, so the stream
does not depend on the motion. The estimate is integrated at the tick's mid heading and lives
in the *odometry frame*: its origin is the pose where the odometry started (the episode's
start pose), x along the start heading. Exact numbers: docs/simulator.md, "Odometry".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wavego._angles import wrap
from wavego.errors import ConfigError

Pose = tuple[float, float, float]


def _range(name: str, value: object) -> None:
    ok = (isinstance(value, tuple) and len(value) == 2
          and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                  for v in value)
          and 0.0 <= value[0] <= value[1])
    if not ok:
        raise ConfigError(name, value, "need (lo, hi) with 0 <= lo <= hi, finite")


@dataclass(frozen=True)
class OdometryConfig:
    """Magnitude ranges of the per-episode errors (each drawn uniformly in its range, with a
    random sign) and the white-noise levels. ``OdometryConfig.exact()`` turns drift off."""

    scale_error: tuple[float, float] = (0.01, 0.03)  # |k|: 1-3 % of distance
    heading_drift_deg_per_m: tuple[float, float] = (0.5, 1.0)  # |h| in deg per metre
    gyro_bias_radps: tuple[float, float] = (0.0, 0.001)  # |b| in rad/s (<= 3.4 deg/min)
    translation_noise: float = 0.005  # σ_t, m per √m travelled
    heading_noise: float = 0.001  # σ_ψ, rad per √s (gyro angle random walk)

    def __post_init__(self) -> None:
        for name in ("scale_error", "heading_drift_deg_per_m", "gyro_bias_radps"):
            _range(name, getattr(self, name))
        if self.scale_error[1] >= 0.5:
            raise ConfigError("scale_error", self.scale_error, "must stay below 0.5")
        for name in ("translation_noise", "heading_noise"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value >= 0):
                raise ConfigError(name, value, "must be a finite number >= 0")

    @staticmethod
    def exact() -> OdometryConfig:
        """No drift and no noise: the estimate is the true pose in the start frame."""
        return OdometryConfig((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0, 0.0)

    def to_dict(self) -> dict[str, object]:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in ((f, getattr(self, f)) for f in self.__dataclass_fields__)}


@dataclass(frozen=True)
class OdometryErrors:
    """One episode's systematic errors: scale k, heading drift h (rad/m), gyro bias b (rad/s)."""

    scale: float
    heading_per_m: float
    gyro_bias: float

    @staticmethod
    def draw(config: OdometryConfig, rng: np.random.Generator) -> OdometryErrors:
        """Three magnitudes and three signs, always in this order (6 draws)."""
        def signed(lo: float, hi: float) -> float:
            size = float(rng.uniform(lo, hi))
            return size if rng.uniform() < 0.5 else -size
        scale = signed(*config.scale_error)
        heading = math.radians(signed(*config.heading_drift_deg_per_m))
        bias = signed(*config.gyro_bias_radps)
        return OdometryErrors(scale, heading, bias)


class Odometry:
    """The drifting estimate of one run; ``update`` once per controller tick with the true
    pose at the tick's end. Draws only from the generator it is given."""

    def __init__(self, start: Pose, config: OdometryConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        self.errors = OdometryErrors.draw(config, rng)
        self._true = start
        self._est = (0.0, 0.0, 0.0)
        self.distance = 0.0  # true distance travelled since the start (m)

    def pose(self) -> Pose:
        """(x, y, yaw) in the odometry frame (origin: the start pose)."""
        return self._est

    def update(self, true_pose: Pose, dt: float) -> Pose:
        """Integrate the motion from the previous true pose to ``true_pose`` over ``dt``."""
        cfg, err = self.config, self.errors
        x0, y0, yaw0 = self._true
        x1, y1, yaw1 = true_pose
        dyaw = wrap(yaw1 - yaw0)
        mid = yaw0 + 0.5 * dyaw
        c, s = math.cos(mid), math.sin(mid)
        dx, dy = x1 - x0, y1 - y0
        fwd, left = c * dx + s * dy, -s * dx + c * dy  # displacement in the body frame
        ds = math.hypot(fwd, left)
        n = self.rng.standard_normal(3)
        sig_t = cfg.translation_noise * math.sqrt(ds)
        fwd_m = (1.0 + err.scale) * fwd + sig_t * float(n[0])
        left_m = (1.0 + err.scale) * left + sig_t * float(n[1])
        dyaw_m = (dyaw + err.heading_per_m * ds + err.gyro_bias * dt
                  + cfg.heading_noise * math.sqrt(max(dt, 0.0)) * float(n[2]))
        ex, ey, eyaw = self._est
        emid = eyaw + 0.5 * dyaw_m
        ce, se = math.cos(emid), math.sin(emid)
        self._est = (ex + ce * fwd_m - se * left_m, ey + se * fwd_m + ce * left_m,
                     wrap(eyaw + dyaw_m))
        self._true = true_pose
        self.distance += ds
        return self._est


def in_frame(origin: Pose, pose: Pose) -> Pose:
    """``pose`` (world frame) expressed in the frame whose origin is ``origin``: the
    drift-free odometry reading of a run that started at ``origin``."""
    ox, oy, oyaw = origin
    c, s = math.cos(oyaw), math.sin(oyaw)
    dx, dy = pose[0] - ox, pose[1] - oy
    return (c * dx + s * dy, -s * dx + c * dy, wrap(pose[2] - oyaw))
