"""Frames: what a robot sends (SPEC §2/§8) — a left colour image, one of a right
image, a disparity map or a depth map, the camera, and the window around the
landmark — built from a frame directory, image files, or numpy arrays.

Encodings (the proto's ``Frame`` and the server's decoder):

- ``left`` / ``right``: RGB8 PNG or JPEG bytes;
- ``disparity``: 16-bit grey PNG holding round(d·256) (0 = invalid), or raw
  little-endian float32 pixels (0 / NaN / inf = invalid; negative values are valid
  with ``doffs``);
- ``depth``: 16-bit grey PNG in millimetres (0 = invalid), or raw little-endian
  float32 metres (non-finite or <= 0 = invalid).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence, Union

from . import png
from ._pb.landmark.v1 import registry_pb2 as pb

ImageInput = Union[bytes, bytearray, memoryview, str, os.PathLike, Any]
"""Bytes of an encoded image, a path to one, or a numpy array."""

DEPTH_SOURCES = ("right", "disparity", "depth")


@dataclass(frozen=True)
class Camera:
    """Rectified pinhole stereo camera: focal lengths and principal point in pixels,
    baseline in metres, ``doffs`` the principal-point offset between the two views
    (Middlebury), and the image size."""

    fx: float
    fy: float
    cx: float
    cy: float
    baseline_m: float = 0.0
    doffs: float = 0.0
    width: int = 0
    height: int = 0

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> "Camera":
        return cls(**{f.name: d[f.name] for f in dataclasses.fields(cls) if d.get(f.name) is not None})

    def to_proto(self) -> pb.Camera:
        return pb.Camera(**dataclasses.asdict(self))


@dataclass(frozen=True)
class Window:
    """The landmark's bounding box in the left image, pixels."""

    x: int
    y: int
    w: int
    h: int

    @classmethod
    def of(cls, value: "Window | Sequence[int] | Mapping[str, int]") -> "Window":
        if isinstance(value, Window):
            return value
        if isinstance(value, Mapping):
            return cls(int(value["x"]), int(value["y"]), int(value["w"]), int(value["h"]))
        x, y, w, h = value
        return cls(int(x), int(y), int(w), int(h))

    def to_proto(self) -> pb.Window:
        return pb.Window(x=self.x, y=self.y, w=self.w, h=self.h)


@dataclass(frozen=True)
class Pose:
    """Robot pose in the map frame (x, y horizontal, z up; metres): ``yaw_deg`` or a
    unit quaternion ``orientation`` (w, x, y, z)."""

    x: float
    y: float
    z: float = 0.0
    yaw_deg: float | None = None
    orientation: tuple[float, float, float, float] | None = None

    @classmethod
    def of(cls, value: "Pose | Mapping[str, Any] | Sequence[float]") -> "Pose":
        """From a Pose, the JSON shape (``{"x", "y", "z", "yaw_deg" | "orientation":
        [w, x, y, z]}``), or a tuple (x, y[, z[, yaw_deg]])."""
        if isinstance(value, Pose):
            return value
        if isinstance(value, Mapping):
            o = value.get("orientation")
            return cls(float(value["x"]), float(value["y"]), float(value.get("z") or 0.0),
                       value.get("yaw_deg"), tuple(o) if o is not None else None)  # type: ignore[arg-type]
        return cls(*value)

    def to_proto(self) -> pb.Pose:
        p = pb.Pose(x=self.x, y=self.y, z=self.z)
        if self.yaw_deg is not None:
            p.yaw_deg = self.yaw_deg
        if self.orientation is not None:
            w, x, y, z = self.orientation
            p.orientation.CopyFrom(pb.Quaternion(w=w, x=x, y=y, z=z))
        return p


@dataclass
class Frame:
    """One stereo frame. Build it with :meth:`from_dir`, :meth:`from_files` or
    :meth:`from_arrays`; ``to_proto()`` gives the ``landmark.v1.Frame``.

    ``meta`` keeps the rest of a frame directory's ``meta.json`` (robot_id,
    sensor_id, pose, mode, label, view_yaw_deg, observation_id, and for queries k,
    filter, ...): :class:`Client` uses it for every argument not given explicitly.
    """

    left: bytes
    camera: Camera
    window: Window
    right: bytes | None = None
    disparity: bytes | None = None
    depth: bytes | None = None
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    # PipelineParams overrides, the JSON shape: bins, m, z_th, patch, statistic, axis_camera
    params: dict[str, Any] | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    source: str | None = None

    def __post_init__(self) -> None:
        given = [n for n in DEPTH_SOURCES if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError(
                f"a frame needs exactly one of right, disparity or depth, got {given or 'none'}")
        self.window = Window.of(self.window)

    @property
    def depth_source(self) -> str:
        """``"right"``, ``"disparity"`` or ``"depth"``."""
        return next(n for n in DEPTH_SOURCES if getattr(self, n) is not None)

    def to_proto(self) -> pb.Frame:
        f = pb.Frame(left=self.left, camera=self.camera.to_proto(), window=self.window.to_proto(),
                     pitch_deg=self.pitch_deg, roll_deg=self.roll_deg)
        setattr(f, self.depth_source, getattr(self, self.depth_source))
        if self.params:
            from .client import assign  # one generic dict -> message mapping

            for key, value in self.params.items():
                if value is not None:
                    assign(f.params, key, value)
        return f

    def content_id(self, robot_id: str = "") -> str:
        """The frame's observation id when it names none, derived as the CLI derives
        it (docs/API.md, "Idempotency"): ``frame-`` and 40 hex digits of SHA-256 over
        ``landmark-registry/observation/1\\n``, the robot id, ``\\n``, the depth source
        (``right`` | ``disparity`` | ``depth``), ``\\n``, then the left image's and
        the depth source's bytes, each after its length as a little-endian u64. The
        same frame sent by either is then one observation."""
        h = hashlib.sha256(b"landmark-registry/observation/1\n")
        h.update(robot_id.encode() + b"\n" + self.depth_source.encode() + b"\n")
        for part in (self.left, getattr(self, self.depth_source)):
            h.update(len(part).to_bytes(8, "little") + part)
        return "frame-" + h.hexdigest()[:40]

    # ---- constructors -------------------------------------------------------------

    @classmethod
    def from_dir(cls, path: str | os.PathLike) -> "Frame":
        """A frame directory as the demo and the CLI write it: ``meta.json`` (camera,
        window, pitch/roll, params, provenance, ...), ``left.png`` or ``left.jpg``,
        and ``right.png|jpg``, ``disparity.png|f32`` or ``depth.png|f32``."""
        d = Path(path)
        meta_path = d / "meta.json"
        try:
            meta = json.loads(meta_path.read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"{d}: no meta.json (not a frame directory)") from None
        except json.JSONDecodeError as e:
            raise ValueError(f"{meta_path}: {e}") from None

        def first(*names: str) -> Path | None:
            return next((d / n for n in names if (d / n).exists()), None)

        left = first("left.png", "left.jpg", "left.jpeg")
        if left is None:
            raise FileNotFoundError(f"{d}: no left.png or left.jpg")
        sources = {"right": first("right.png", "right.jpg", "right.jpeg"),
                   "disparity": first("disparity.png", "disparity.f32"),
                   "depth": first("depth.png", "depth.f32")}
        name = next((n for n in DEPTH_SOURCES if sources[n] is not None), None)
        if name is None:
            raise FileNotFoundError(f"{d}: needs right.png, disparity.png or depth.png")
        if "camera" not in meta or "window" not in meta:
            raise ValueError(f"{meta_path}: needs camera and window")
        rest = {k: v for k, v in meta.items()
                if k not in ("camera", "window", "pitch_deg", "roll_deg", "params") and v is not None}
        params = {k: v for k, v in (meta.get("params") or {}).items() if v is not None}
        return cls(left=left.read_bytes(), camera=Camera.from_json(meta["camera"]),
                   window=Window.of(meta["window"]),
                   pitch_deg=float(meta.get("pitch_deg") or 0.0),
                   roll_deg=float(meta.get("roll_deg") or 0.0),
                   params=params or None, meta=rest, source=str(d),
                   **{name: sources[name].read_bytes()})  # type: ignore[union-attr]

    @classmethod
    def from_arrays(cls, left: ImageInput, *, camera: Camera | Mapping[str, Any],
                    right: ImageInput | None = None, disparity: ImageInput | None = None,
                    depth: ImageInput | None = None,
                    window: Window | Sequence[int] | None = None,
                    pitch_deg: float = 0.0, roll_deg: float = 0.0,
                    params: Mapping[str, Any] | None = None,
                    map_encoding: str = "auto", **meta: Any) -> "Frame":
        """A frame from numpy arrays (or encoded bytes, or paths, mixed freely).

        - ``left`` / ``right``: ``uint8`` HxWx3 RGB (HxWx4 RGBA and HxW grey too);
        - ``disparity``: float HxW pixels (NaN / inf / 0 = invalid), or ``uint16``
          HxW already holding d·256;
        - ``depth``: float HxW metres (NaN / <= 0 = invalid), or ``uint16`` HxW mm.

        Float maps go as 16-bit PNG when they fit (``map_encoding="auto"``: disparity
        in [0, 256), depth in [0, 65.535 m]; finer than 1/256 px or 1 mm is rounded)
        and as raw float32 otherwise (e.g. negative disparities with ``doffs``);
        ``"png16"`` or ``"f32"`` forces one. The camera's width and height default to
        the left image's; the window defaults to the whole image. Extra keyword
        arguments (robot_id, mode, label, ...) go to ``meta``.
        """
        if map_encoding not in ("auto", "png16", "f32"):
            raise ValueError(f"map_encoding must be auto, png16 or f32, got {map_encoding!r}")
        left_bytes, size = _image_bytes("left", left)
        if isinstance(camera, Mapping):
            camera = Camera.from_json(camera)
        if (camera.width == 0 or camera.height == 0) and size is not None:
            camera = dataclasses.replace(camera, width=size[0], height=size[1])
        given = {n: v for n, v in (("right", right), ("disparity", disparity), ("depth", depth))
                 if v is not None}
        if len(given) != 1:
            raise ValueError(
                f"pass exactly one of right, disparity or depth, got {sorted(given) or 'none'}")
        (name, value), = given.items()
        if name == "right":
            data, _ = _image_bytes("right", value)
        else:
            data = _map_bytes(name, value, map_encoding)
        if window is None:
            if not (camera.width and camera.height):
                raise ValueError("window is required when the image size is unknown (JPEG bytes)")
            window = Window(0, 0, camera.width, camera.height)
        return cls(left=left_bytes, camera=camera, window=Window.of(window),
                   pitch_deg=pitch_deg, roll_deg=roll_deg,
                   params=dict(params) if params else None,
                   meta={k: v for k, v in meta.items() if v is not None}, **{name: data})

    from_files = from_arrays
    """Same as :meth:`from_arrays`: every image argument takes a path, bytes or an array."""


# ---- encoding helpers ------------------------------------------------------------------


def _is_array(value: Any) -> bool:
    return hasattr(value, "__array_interface__") or hasattr(value, "__array__")


def _read(name: str, value: Any) -> bytes | None:
    if isinstance(value, (bytes, bytearray, memoryview)):
        return bytes(value)
    if isinstance(value, (str, os.PathLike)):
        return Path(value).read_bytes()
    if _is_array(value):
        return None
    raise TypeError(f"{name}: expected bytes, a path or a numpy array, got {type(value).__name__}")


def _image_bytes(name: str, value: Any) -> tuple[bytes, tuple[int, int] | None]:
    """Encoded colour image bytes and (width, height) when known."""
    data = _read(name, value)
    if data is None:
        import numpy as np

        a = np.asarray(value)
        if a.dtype != np.uint8:
            raise ValueError(f"{name}: colour images must be uint8, got {a.dtype}")
        data = png.png_from_array(a)
        return data, (a.shape[1], a.shape[0])
    info = png.png_info(data)
    if info is None and not data.startswith(b"\xff\xd8"):
        raise ValueError(f"{name}: not a PNG or JPEG file")
    return data, (info.width, info.height) if info else None


def _map_bytes(name: str, value: Any, encoding: str) -> bytes:
    data = _read(name, value)
    if data is not None:
        return data  # already encoded: a 16-bit PNG or raw float32, sent as is
    import numpy as np

    a = np.asarray(value)
    if a.ndim != 2:
        raise ValueError(f"{name}: expected an HxW array, got shape {a.shape}")
    if a.dtype == np.uint16:
        if encoding == "f32":
            raise ValueError(f"{name}: uint16 maps are PNG-scaled already; pass floats for f32")
        return png.png_from_array(a)
    if not np.issubdtype(a.dtype, np.floating):
        raise ValueError(f"{name}: expected a float array (or uint16 PNG units), got {a.dtype}")
    scale, top = (256.0, 65535 / 256.0) if name == "disparity" else (1000.0, 65.535)
    a = a.astype(np.float64)
    finite = np.isfinite(a)
    valid = finite & ((a != 0) if name == "disparity" else (a > 0))
    fits = bool(np.all((a[valid] > 0) & (a[valid] <= top)))
    if encoding == "png16" and not fits:
        raise ValueError(f"{name}: values outside (0, {top:g}] do not fit a 16-bit PNG; "
                         "use map_encoding='f32'")
    if encoding == "f32" or (encoding == "auto" and not fits):
        out = np.where(valid, a, np.nan).astype("<f4")
        return out.tobytes()
    scaled = np.zeros(a.shape, dtype=np.uint16)
    # a valid value never rounds to 0 (which would mean invalid)
    scaled[valid] = np.clip(np.rint(a[valid] * scale), 1, 65535).astype(np.uint16)
    return png.png_from_array(scaled)
