"""Real depth data -> the same segmented cloud as the simulated camera (`pointcloud.py`).

Input: a depth image (H, W) in metres (camera z, OpenCV axes; 0, negative or non-finite = no
return), intrinsics (`camera.Intrinsics`: fovy, or fx, fy, cx, cy via `Intrinsics.from_matrix`),
an object mask (H, W) bool, and either the camera extrinsics (`camera.Camera`, world -> camera;
the cloud's source frame is then the world) or only the gravity direction in camera coordinates
(e.g. from the sensor's IMU; the source frame is then the camera). Each pixel centre is
unprojected, p = z ((i - cx) / fx, (j - cy) / fy, 1), and the points go through the very same
`cloud_from_pixels` as the simulation: camera-base frame, crop, recentre, FPS with the same
object / environment split.

Files: .npy (float: metres; integer: millimetres), .npz (array "depth" / "mask", else the first
array), .png (16-bit: millimetres, the RealSense / Kinect / Azure convention; masks: any bit
depth, nonzero = object). PNG goes through Pillow or OpenCV when installed, else through a small
reader here (grayscale 8 / 16 bit, non-interlaced), so the CPU machines need neither.

Flying pixels on object silhouettes (depth mixed between object and background) enter the
cloud as they are; erode real masks by a pixel or two before calling.
"""

from __future__ import annotations

import functools
import pathlib
import struct
import zlib

import jax
import jax.numpy as jnp
import numpy as np

from mjx_preafford.perception.camera import Camera, CameraError, Intrinsics, base_rotation, world_to_base
from mjx_preafford.perception.pointcloud import CloudConfig, PointCloud, cloud_from_pixels

__all__ = ["cloud_from_depth", "load_depth", "load_mask", "pixels_from_depth", "save_png16"]


# --------------------------------------------------------------------------- jit core


def pixels_from_depth(depth: jax.Array, intrinsics: Intrinsics) -> tuple[jax.Array, jax.Array]:
    """Unproject every pixel centre. depth (H, W) m -> points (H, W, 3) m camera frame, valid (H, W)."""
    depth = jnp.asarray(depth, jnp.float32)
    j, i = jnp.meshgrid(jnp.arange(depth.shape[0], dtype=jnp.float32), jnp.arange(depth.shape[1], dtype=jnp.float32),
                        indexing="ij")
    valid = jnp.isfinite(depth) & (depth > 0)
    z = jnp.where(valid, depth, 0.0)
    pts = jnp.stack([(i - intrinsics.c_x) / intrinsics.f_x * z, (j - intrinsics.c_y) / intrinsics.f_y * z, z], -1)
    return pts, valid


@functools.partial(jax.jit, static_argnames=("intrinsics", "config"))
def _cloud_world(depth, mask, camera: Camera, key, *, intrinsics: Intrinsics, config: CloudConfig) -> PointCloud:
    pts, valid = pixels_from_depth(depth, intrinsics)
    pw = pts.reshape(-1, 3) @ camera.rotation + camera.position  # R^T p_cam + c
    return cloud_from_pixels(pw, valid.reshape(-1), mask.reshape(-1), world_to_base(camera), camera.position, key,
                             config=config)


@functools.partial(jax.jit, static_argnames=("intrinsics", "config"))
def _cloud_camera(depth, mask, gravity, key, *, intrinsics: Intrinsics, config: CloudConfig) -> PointCloud:
    pts, valid = pixels_from_depth(depth, intrinsics)
    return cloud_from_pixels(pts.reshape(-1, 3), valid.reshape(-1), mask.reshape(-1), base_rotation(-gravity),
                             jnp.zeros(3, jnp.float32), key, config=config)


# --------------------------------------------------------------------------- host wrapper


def cloud_from_depth(depth, intrinsics: Intrinsics, object_mask, *, camera: Camera | None = None, gravity=None,
                     key: jax.Array | None = None, config: CloudConfig = CloudConfig(),
                     max_depth: float | None = None, require_object: bool = True) -> PointCloud:
    """A depth image (array or file) and object mask -> PointCloud (no batch axis).

    depth: (H, W) metres, or a path (see `load_depth`); object_mask: (H, W) bool or a path;
    intrinsics: must match the image size; camera: extrinsics (world -> camera) or None;
    gravity: (3,) direction of gravity in camera coordinates (any length) when camera is None;
    key: PRNG key for thinning and FPS (default PRNGKey(0)); max_depth: returns beyond it (m)
    are dropped. require_object: raise if no object pixel lies in the crop (else check .valid).
    Raises CameraError for mismatched shapes, an empty mask, or a missing frame.
    """
    depth = load_depth(depth) if isinstance(depth, (str, pathlib.Path)) else np.asarray(depth, np.float32)
    mask = load_mask(object_mask) if isinstance(object_mask, (str, pathlib.Path)) else np.asarray(object_mask)
    if not isinstance(intrinsics, Intrinsics):
        raise CameraError(f"intrinsics must be a camera.Intrinsics, got {type(intrinsics).__name__}")
    if depth.ndim != 2:
        raise CameraError(f"depth image must be (H, W), got shape {depth.shape}")
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise CameraError(f"depth image is {depth.shape[0]} x {depth.shape[1]} (H x W) but the intrinsics say "
                          f"{intrinsics.height} x {intrinsics.width}")
    if mask.shape != depth.shape:
        raise CameraError(f"object mask shape {mask.shape} differs from the depth image's {depth.shape}")
    if mask.dtype != bool:
        mask = mask != 0
    if max_depth is not None:
        depth = np.where(depth <= max_depth, depth, 0.0).astype(np.float32)
    good = np.isfinite(depth) & (depth > 0)
    if not mask.any():
        raise CameraError("object mask is empty")
    if not (mask & good).any():
        raise CameraError(f"object mask has {int(mask.sum())} pixels but none has a valid depth")
    key = jax.random.PRNGKey(0) if key is None else key
    if camera is not None:
        cam = Camera(jnp.asarray(camera.rotation, jnp.float32), jnp.asarray(camera.position, jnp.float32))
        if cam.rotation.shape != (3, 3) or cam.position.shape != (3,):
            raise CameraError(f"camera must be one Camera ((3, 3), (3,)), got {cam.rotation.shape}, {cam.position.shape}")
        cloud = _cloud_world(depth, mask, cam, key, intrinsics=intrinsics, config=config)
    elif gravity is not None:
        g = np.asarray(gravity, np.float64)
        if g.shape != (3,) or not np.all(np.isfinite(g)) or np.linalg.norm(g) == 0:
            raise CameraError(f"gravity must be a non-zero (3,) vector in camera coordinates, got {gravity!r}")
        cloud = _cloud_camera(depth, mask, jnp.asarray(g / np.linalg.norm(g), jnp.float32), key,
                              intrinsics=intrinsics, config=config)
    else:
        raise CameraError("give camera (extrinsics) or gravity (direction in camera coordinates) to fix the frame")
    if require_object and not bool(cloud.valid):
        raise CameraError("no object pixel with valid depth lies inside the crop")
    return cloud


# --------------------------------------------------------------------------- files


def _load_array(path: pathlib.Path, name: str) -> np.ndarray:
    if path.suffix == ".npy":
        return np.load(path)
    with np.load(path) as z:
        if name in z.files:
            return z[name]
        if not z.files:
            raise CameraError(f"{path} holds no arrays")
        return z[z.files[0]]


def _read_image_file(path, what: str) -> np.ndarray:
    """A .npy / .npz (array named `what`, else the first) / .png image file, raw."""
    path = pathlib.Path(path)
    if not path.exists():
        raise CameraError(f"{what} file {path} does not exist")
    if path.suffix in (".npy", ".npz"):
        return _load_array(path, what)
    if path.suffix == ".png":
        return read_png(path)
    raise CameraError(f"unsupported {what} file {path}: expected .npy, .npz or .png")


def load_depth(path, scale: float | None = None) -> np.ndarray:
    """Depth image file -> (H, W) float32 metres. scale: metres per stored unit; default 1 for
    float arrays, 0.001 for integer ones (millimetre .png / .npy)."""
    raw = _read_image_file(path, "depth")
    if scale is None:
        scale = 0.001 if np.issubdtype(raw.dtype, np.integer) else 1.0
    return (raw.astype(np.float64) * scale).astype(np.float32)


def load_mask(path) -> np.ndarray:
    """Mask file (.npy / .npz array "mask" / .png) -> (H, W) bool, nonzero = object."""
    raw = _read_image_file(path, "mask")
    return raw.reshape(raw.shape[:2]) != 0 if raw.ndim == 2 else np.any(raw != 0, axis=-1)


def save_png16(path, depth_m: np.ndarray) -> None:
    """Write metres as a 16-bit grayscale PNG of millimetres (0 = no return; clipped at 65.535 m)."""
    mm = np.asarray(depth_m, np.float64) * 1000.0
    mm = np.where(np.isfinite(mm) & (mm > 0), np.clip(np.round(mm), 0, 65535), 0).astype(">u2")
    h, w = mm.shape
    raw = b"".join(b"\x00" + mm[r].tobytes() for r in range(h))  # filter type 0 on every row

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    pathlib.Path(path).write_bytes(png)


def read_png(path) -> np.ndarray:
    """PNG -> array (H, W) or (H, W, C), uint8 / uint16, through Pillow, OpenCV or `_read_png`."""
    try:
        from PIL import Image
        with Image.open(path) as im:
            return np.array(im)
    except ImportError:
        pass
    try:
        import cv2
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is not None:
            return img
    except ImportError:
        pass
    return _read_png(pathlib.Path(path).read_bytes())


def _read_png(data: bytes) -> np.ndarray:
    """Minimal decoder: grayscale (colour type 0) or RGB(A) 8 / 16 bit, no interlace, filters 0-4."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise CameraError("not a PNG file")
    pos, idat, hdr = 8, [], None
    while pos < len(data):
        (n,), tag = struct.unpack(">I", data[pos:pos + 4]), data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if tag == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif tag == b"IDAT":
            idat.append(body)
        elif tag == b"IEND":
            break
    if hdr is None:
        raise CameraError("PNG has no IHDR chunk")
    w, h, bits, ctype, _, _, interlace = hdr
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(ctype)
    if channels is None or bits not in (8, 16) or interlace:
        raise CameraError(f"PNG colour type {ctype}, {bits} bit, interlace {interlace} unsupported without "
                          "Pillow or OpenCV")
    bpp = channels * bits // 8
    stride = w * bpp
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8).reshape(h, stride + 1)
    out = np.zeros((h, stride), np.uint8)
    prev = np.zeros(stride, np.int64)
    for r in range(h):
        ftype, line = raw[r, 0], raw[r, 1:].astype(np.int64)
        if ftype == 0:
            cur = line
        elif ftype == 1:  # Sub: a running sum per byte lane
            cur = (np.cumsum(line.reshape(-1, bpp), axis=0) % 256).reshape(-1)
        elif ftype == 2:
            cur = (line + prev) % 256
        elif ftype in (3, 4):  # Average, Paeth: sequential along the row
            cur = line.copy()
            for x in range(stride):
                a = cur[x - bpp] if x >= bpp else 0
                b = prev[x]
                if ftype == 3:
                    cur[x] = (line[x] + (a + b) // 2) % 256
                else:
                    c = prev[x - bpp] if x >= bpp else 0
                    p = a + b - c
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                    cur[x] = (line[x] + pred) % 256
        else:
            raise CameraError(f"PNG row {r} has unknown filter type {ftype}")
        out[r], prev = cur, cur
    img = out.view(">u2").astype(np.uint16) if bits == 16 else out
    return img.reshape(h, w) if channels == 1 else img.reshape(h, w, channels)
