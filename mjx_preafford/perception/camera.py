"""Virtual depth camera: intrinsics, pose sampling and the frames a point cloud is expressed in.

Conventions (used by `pointcloud.py` and `depth.py` alike):

* **Camera frame** (OpenCV): x to the image's right, y down the image, and the camera **looks
  along +z**; depth is the z coordinate (m), not the distance along the ray.
  `Camera.rotation` R maps world to camera, `Camera.position` c is the optical centre in the
  world: ``p_cam = R @ (p_world - c)``.
* **Pixels** (OpenCV): pixel (row j, column i) has its centre at image coordinates (u, v) = (i, j)
  and covers [i - 0.5, i + 0.5) x [j - 0.5, j + 0.5). ``u = fx x / z + cx``, ``v = fy y / z + cy``.
  The default principal point is the image centre, cx = (W - 1) / 2, cy = (H - 1) / 2.
* **Camera-base frame** (the output cloud's frame; where2act / PreAfford's "camera base"): gravity
  aligned, z up (against gravity), x the horizontal projection of the optical axis (pointing away
  from the camera), y = z cross x (to the camera's left). The cloud's origin is the crop centre
  (`pointcloud.py`: the mean of the visible object points). It depends only on the camera's
  orientation and gravity, so a real camera with a known gravity direction (IMU, or known
  extrinsics) gives the same frame.

Defaults follow the original PreAfford code: 448 x 448 images, fovy 35 degrees, cameras 2 to
3.6 m from the object at 30 to 60 degrees elevation (the paper's text says 3 to 5 m). The
azimuth is drawn from the full circle; the look-at point is jittered so that the object is not
always in the image centre.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.sim.kinematics import quat_to_mat  # noqa: F401  (re-exported)
from mjx_preafford.core.errors import PreAffordError

__all__ = ["Camera", "CameraConfig", "CameraError", "Intrinsics", "PoseConfig", "base_rotation",
           "look_at", "pixel_footprint", "quat_to_mat", "sample_camera", "sample_cameras",
           "world_to_base"]


class CameraError(PreAffordError):
    """Bad camera intrinsics or pose ranges, a bad depth image or mask, or a cloud without object."""


def _check_range(name: str, rng, lo: float | None = None, hi: float | None = None) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in rng)
    except (TypeError, ValueError) as exc:
        raise CameraError(f"{name} must be a (min, max) pair of numbers, got {rng!r}") from exc
    if not (math.isfinite(a) and math.isfinite(b)) or a > b:
        raise CameraError(f"{name} must be finite with min <= max, got {rng!r}")
    if (lo is not None and a < lo) or (hi is not None and b > hi):
        raise CameraError(f"{name} = {rng!r} lies outside [{lo}, {hi}]")
    return a, b


@dataclasses.dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics; hashable, so it is a static argument of the jitted renderers.

    width, height: image size (pixels). fovy: vertical field of view (degrees, in (0, 180)).
    fx, fy, cx, cy: focal lengths and principal point (pixels, OpenCV convention); None means
    square pixels from fovy (fx = fy = (H / 2) / tan(fovy / 2)) and the image centre.
    """

    width: int = 448
    height: int = 448
    fovy: float = 35.0
    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None

    def __post_init__(self):
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise CameraError(f"Intrinsics.{name} must be a positive integer, got {v!r}")
        if not (isinstance(self.fovy, (int, float)) and 0.0 < float(self.fovy) < 180.0):
            raise CameraError(f"Intrinsics.fovy must be in (0, 180) degrees, got {self.fovy!r}")
        for name in ("fx", "fy"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(float(v)) and float(v) > 0):
                raise CameraError(f"Intrinsics.{name} must be a positive focal length in pixels, got {v!r}")
        for name in ("cx", "cy"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(float(v)):
                raise CameraError(f"Intrinsics.{name} must be finite, got {v!r}")

    @classmethod
    def from_matrix(cls, k, width: int, height: int) -> "Intrinsics":
        """From a 3x3 camera matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (pixels)."""
        k = np.asarray(k, dtype=np.float64)
        if k.shape != (3, 3):
            raise CameraError(f"camera matrix must be 3x3, got shape {k.shape}")
        fy = float(k[1, 1])
        if not fy > 0:
            raise CameraError(f"camera matrix has fy = {fy!r}; it must be positive")
        fovy = math.degrees(2.0 * math.atan(0.5 * height / fy))
        return cls(int(width), int(height), fovy, float(k[0, 0]), fy, float(k[0, 2]), float(k[1, 2]))

    @property
    def f_x(self) -> float:
        return float(self.fx) if self.fx is not None else self.f_y

    @property
    def f_y(self) -> float:
        if self.fy is not None:
            return float(self.fy)
        return 0.5 * self.height / math.tan(math.radians(self.fovy) / 2.0)

    @property
    def c_x(self) -> float:
        return float(self.cx) if self.cx is not None else (self.width - 1) / 2.0

    @property
    def c_y(self) -> float:
        return float(self.cy) if self.cy is not None else (self.height - 1) / 2.0

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.f_x, 0, self.c_x], [0, self.f_y, self.c_y], [0, 0, 1]], np.float64)


def pixel_footprint(intrinsics: Intrinsics, depth: float) -> float:
    """Side (m) of one pixel's footprint on a fronto-parallel surface at `depth` m: depth / f.

    448 px at fovy 35 deg: 3.9 mm at 2.8 m, 2.1 mm at 1.5 m; 64 px: 14.8 mm at 1.5 m.
    """
    return float(depth) / min(intrinsics.f_x, intrinsics.f_y)


@dataclasses.dataclass(frozen=True)
class PoseConfig:
    """Ranges (uniform) of the camera pose around a target point.

    distance: optical centre to target (m). elevation: above the horizontal (degrees).
    azimuth: about world z, 0 = camera on the target's +x side (degrees).
    jitter: half-width (m) of the uniform box noise added to the look-at point.
    """

    distance: tuple[float, float] = (2.0, 3.6)
    elevation: tuple[float, float] = (30.0, 60.0)
    azimuth: tuple[float, float] = (-180.0, 180.0)
    jitter: float = 0.05

    def __post_init__(self):
        d = _check_range("PoseConfig.distance", self.distance)
        if d[0] <= 0:
            raise CameraError(f"PoseConfig.distance must be positive, got {self.distance!r}")
        # The base frame needs a horizontal component of the optical axis: no straight-down views.
        _check_range("PoseConfig.elevation", self.elevation, -89.0, 89.0)
        _check_range("PoseConfig.azimuth", self.azimuth)
        if not (math.isfinite(float(self.jitter)) and float(self.jitter) >= 0):
            raise CameraError(f"PoseConfig.jitter must be >= 0 m, got {self.jitter!r}")


@dataclasses.dataclass(frozen=True)
class CameraConfig:
    """Intrinsics plus pose ranges; the paper's defaults."""

    intrinsics: Intrinsics = Intrinsics()
    pose: PoseConfig = PoseConfig()

    @classmethod
    def smoke(cls) -> "CameraConfig":
        """A 64 x 64 camera for CPU tests."""
        return cls(Intrinsics(64, 64, 35.0), PoseConfig())


class Camera(NamedTuple):
    """Extrinsics (a pytree; leading batch axes allowed).

    rotation: (..., 3, 3) float32, world -> camera (OpenCV axes, looks along +z).
    position: (..., 3) float32, optical centre in the world (m).
    """

    rotation: jax.Array
    position: jax.Array


def _normalize(v, eps=1e-12):
    return v / jnp.maximum(jnp.linalg.norm(v, axis=-1, keepdims=True), eps)


def look_at(position, target, up=(0.0, 0.0, 1.0)) -> Camera:
    """The camera at `position` (3,) m looking at `target` (3,) m, image 'up' towards `up`.

    Undefined when the view direction is parallel to `up` (PoseConfig keeps |elevation| < 89 deg).
    """
    position = jnp.asarray(position, jnp.float32)
    target = jnp.asarray(target, jnp.float32)
    up = jnp.broadcast_to(jnp.asarray(up, jnp.float32), position.shape)
    z = _normalize(target - position)
    x = _normalize(jnp.cross(z, up))  # image right
    y = jnp.cross(z, x)  # image down
    return Camera(jnp.stack([x, y, z], axis=-2), position)


def sample_camera(key: jax.Array, config: PoseConfig | CameraConfig, target) -> Camera:
    """One camera pose around `target` (3,) m; jit- and vmap-able (config is static data).

    Position: target + distance * (cos e cos a, cos e sin a, sin e); looks at target + jitter.
    """
    pose = config.pose if isinstance(config, CameraConfig) else config
    target = jnp.asarray(target, jnp.float32)
    k_d, k_e, k_a, k_j = jax.random.split(key, 4)
    d = jax.random.uniform(k_d, (), jnp.float32, *pose.distance)
    e = jnp.deg2rad(jax.random.uniform(k_e, (), jnp.float32, *pose.elevation))
    a = jnp.deg2rad(jax.random.uniform(k_a, (), jnp.float32, *pose.azimuth))
    look = target + jax.random.uniform(k_j, (3,), jnp.float32, -pose.jitter, pose.jitter)
    offset = d * jnp.stack([jnp.cos(e) * jnp.cos(a), jnp.cos(e) * jnp.sin(a), jnp.sin(e)])
    return look_at(target + offset, look)


def sample_cameras(key: jax.Array, config: PoseConfig | CameraConfig, targets) -> Camera:
    """A batch: targets (B, 3) m -> Camera with (B, 3, 3) and (B, 3); one key split B ways."""
    targets = jnp.asarray(targets, jnp.float32)
    keys = jax.random.split(key, targets.shape[0])
    return jax.vmap(sample_camera, in_axes=(0, None, 0))(keys, config, targets)


def base_rotation(up_cam: jax.Array) -> jax.Array:
    """Camera -> camera-base rotation (3, 3) from the up direction (3,) in camera coordinates.

    Rows are the base axes in camera coordinates: x = optical axis (0, 0, 1) made horizontal,
    z = up, y = z cross x. For a camera looking straight up or down the optical axis has no
    horizontal part; x then falls back to the image's "up" direction (-y) made horizontal.
    """
    up = _normalize(jnp.asarray(up_cam, jnp.float32))
    def horiz(v):
        return v - jnp.dot(v, up) * up
    fwd = horiz(jnp.array([0.0, 0.0, 1.0], jnp.float32))
    alt = horiz(jnp.array([0.0, -1.0, 0.0], jnp.float32))
    x = _normalize(jnp.where(jnp.linalg.norm(fwd) > 1e-6, fwd, alt))
    return jnp.stack([x, jnp.cross(up, x), up])


def world_to_base(camera: Camera) -> jax.Array:
    """World -> camera-base rotation (3, 3) of a (single) camera with world z up."""
    r_wc = camera.rotation
    return base_rotation(r_wc[:, 2]) @ r_wc
