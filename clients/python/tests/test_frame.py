"""Frames from directories, files and arrays, and the request mapping, without a server."""

import json
import math
import struct
import tempfile
import unittest
from pathlib import Path

from landmark_registry_client import Camera, Frame, Pose, Window, assign, png, registry_pb2 as pb
from landmark_registry_client.client import _request

try:
    import numpy as np
except ImportError:
    np = None

CAMERA = Camera(fx=500, fy=500, cx=3.5, cy=2.5, baseline_m=0.12, width=8, height=6)


def rgb_png(w=8, h=6):
    return png.encode_png(bytes((i * 7) & 0xFF for i in range(w * h * 3)), w, h, "rgb8")


def grey16(data):
    """Values of a 16-bit grey PNG (via the package decoder)."""
    d = png.decode_png(data)
    assert (d.bit_depth, d.channels) == (16, 1)
    return list(struct.unpack(f">{d.width * d.height}H", d.data)), (d.width, d.height)


class FrameDirTest(unittest.TestCase):
    def write_dir(self, root, depth_name="disparity.png", **meta):
        d = Path(root) / "kiosk_az045"
        d.mkdir()
        (d / "left.png").write_bytes(rgb_png())
        (d / depth_name).write_bytes(b"depth bytes")
        body = {"camera": {"fx": 500.0, "fy": 500.0, "cx": 3.5, "cy": 2.5, "baseline_m": 0.12,
                           "doffs": 0.0, "width": 8, "height": 6},
                "window": {"x": 1, "y": 2, "w": 5, "h": 3}, "pitch_deg": 4.5, "roll_deg": 0.0,
                "robot_id": "robot_a", "sensor_id": "robot_a-stereo", "pose": None,
                "mode": "auto", "label": "kiosk", "view_yaw_deg": None, "observation_id": None,
                "params": {"bins": None, "axis_camera": [0.0, 0.5, 3.0]}, "k": None}
        body.update(meta)
        (d / "meta.json").write_text(json.dumps(body))
        return d

    def test_reads_a_demo_style_directory(self):
        with tempfile.TemporaryDirectory() as tmp:
            f = Frame.from_dir(self.write_dir(tmp))
        self.assertEqual(f.depth_source, "disparity")
        self.assertEqual(f.disparity, b"depth bytes")
        self.assertEqual(f.window, Window(1, 2, 5, 3))
        self.assertEqual(f.camera, CAMERA)
        self.assertEqual(f.params, {"axis_camera": [0.0, 0.5, 3.0]})
        # nulls are dropped; frame fields are not repeated in meta
        self.assertEqual(f.meta, {"robot_id": "robot_a", "sensor_id": "robot_a-stereo",
                                  "mode": "auto", "label": "kiosk"})
        p = f.to_proto()
        self.assertEqual(p.WhichOneof("depth_source"), "disparity")
        self.assertEqual(list(p.params.axis_camera), [0.0, 0.5, 3.0])
        self.assertFalse(p.params.HasField("bins"))
        self.assertAlmostEqual(p.pitch_deg, 4.5)

    def test_meta_fills_the_request_and_arguments_win(self):
        with tempfile.TemporaryDirectory() as tmp:
            f = Frame.from_dir(self.write_dir(tmp, pose={"x": 1, "y": 2, "yaw_deg": 30}))
        r = _request(pb.IngestFrameRequest, {"mode": "create", "observation_id": "o-1"}, f.meta,
                     skip=("frame",))
        self.assertEqual((r.provenance.robot_id, r.mode, r.label, r.observation_id),
                         ("robot_a", "create", "kiosk", "o-1"))
        self.assertEqual(r.provenance.sensor_id, "robot_a-stereo")
        p = r.provenance.pose
        self.assertEqual((p.x, p.y, p.yaw_deg), (1.0, 2.0, 30.0))
        self.assertFalse(r.HasField("view_yaw_deg"))
        # a keyword wins over the meta, inside the provenance too
        r = _request(pb.IngestFrameRequest, {"robot_id": "robot_b"}, f.meta, skip=("frame",))
        self.assertEqual((r.provenance.robot_id, r.provenance.sensor_id),
                         ("robot_b", "robot_a-stereo"))
        # the provenance whole, or its fields: not both
        r = _request(pb.CreateLandmarkRequest, {"provenance": {"sensor_id": "s"}})
        self.assertEqual(r.provenance.sensor_id, "s")
        with self.assertRaisesRegex(TypeError, "not both"):
            _request(pb.CreateLandmarkRequest, {"provenance": {"sensor_id": "s"}, "robot_id": "r"})
        # query-only keys of the meta go to a query, provenance does not
        q = _request(pb.QueryRequest, {"k": None}, {"k": 3, "robot_id": "x"}, skip=("frame",))
        self.assertEqual(q.k, 3)

    def test_content_id_is_stable_and_content_sensitive(self):
        with tempfile.TemporaryDirectory() as tmp:
            a = Frame.from_dir(self.write_dir(tmp))
        b = Frame(left=a.left, camera=a.camera, window=a.window, disparity=a.disparity,
                  pitch_deg=a.pitch_deg, params=a.params)
        self.assertEqual(a.content_id(), b.content_id())
        self.assertRegex(a.content_id(), r"^frame-[0-9a-f]{40}$")
        b.disparity = b"other"
        self.assertNotEqual(a.content_id(), b.content_id())
        self.assertNotEqual(a.content_id("robot_a"), a.content_id("robot_b"))

    def test_content_id_is_the_clis(self):
        # the vectors src/wire/observation.rs checks: the CLI derives the same ids
        frame = Frame(left=b"left image bytes", camera=Camera(fx=500, fy=500, cx=32, cy=24,
                      width=64, height=48, baseline_m=0.1), window=(0, 0, 8, 8),
                      disparity=b"disparity bytes")
        self.assertEqual(frame.content_id("robot_a"), "frame-46e8e182ba698a2cd1d46db42a5ddcaf70d39d37")
        pair = Frame(left=b"left image bytes", camera=frame.camera, window=(0, 0, 8, 8),
                     right=b"right image bytes")
        self.assertEqual(pair.content_id(), "frame-ca5acf99bb8fc81f933acf7aff84346ec7b8994c")

    def test_missing_parts_are_named(self):
        with tempfile.TemporaryDirectory() as tmp:
            d = self.write_dir(tmp)
            (d / "disparity.png").unlink()
            with self.assertRaisesRegex(FileNotFoundError, "right.png, disparity.png or depth.png"):
                Frame.from_dir(d)
            (d / "meta.json").unlink()
            with self.assertRaisesRegex(FileNotFoundError, "meta.json"):
                Frame.from_dir(d)

    def test_exactly_one_depth_source(self):
        with self.assertRaises(ValueError):
            Frame(left=b"l", camera=CAMERA, window=(0, 0, 1, 1))
        with self.assertRaises(ValueError):
            Frame(left=b"l", camera=CAMERA, window=(0, 0, 1, 1), right=b"r", depth=b"d")

    def test_files_as_bytes_or_paths(self):
        with tempfile.TemporaryDirectory() as tmp:
            left = Path(tmp) / "l.png"
            left.write_bytes(rgb_png())
            f = Frame.from_files(left, right=rgb_png(), camera=Camera(500, 500, 3.5, 2.5, 0.12),
                                 robot_id="r1")
        self.assertEqual((f.camera.width, f.camera.height), (8, 6))  # from the PNG header
        self.assertEqual(f.window, Window(0, 0, 8, 6))
        self.assertEqual(f.meta, {"robot_id": "r1"})
        with self.assertRaisesRegex(ValueError, "window is required"):
            Frame.from_files(b"\xff\xd8\xff\xe0jpeg", right=b"\xff\xd8", camera=Camera(1, 1, 0, 0))
        with self.assertRaisesRegex(ValueError, "not a PNG or JPEG"):
            Frame.from_files(b"GIF89a", right=rgb_png(), camera=CAMERA)

    def test_assign_is_strict_and_recursive(self):
        q = pb.QueryRequest()
        assign(q, "filter", {"robot_id": "a", "label": "kiosk"})
        assign(q, "min_similarity", 0.4)
        self.assertEqual((q.filter.robot_id, q.filter.label, q.min_similarity), ("a", "kiosk", 0.4))
        with self.assertRaisesRegex(TypeError, "no field 'regoin'.*generate.sh"):
            assign(q.filter, "regoin", [0, 0, 1, 1])
        r = pb.Provenance()
        assign(r, "pose", Pose(1, 2, orientation=(1, 0, 0, 0)))
        self.assertEqual(r.pose.orientation.w, 1.0)
        assign(r, "pose", {"x": 3, "y": 4, "orientation": [0, 0, 0, 1]})
        self.assertEqual((r.pose.x, r.pose.orientation.z), (3.0, 1.0))
        r = pb.IngestFrameRequest()
        assign(r, "provenance", {"sensor_id": "s", "pose": Pose(5, 6)})
        self.assertEqual((r.provenance.sensor_id, r.provenance.pose.x), ("s", 5.0))


@unittest.skipIf(np is None, "numpy not installed")
class FrameArraysTest(unittest.TestCase):
    def setUp(self):
        rng = np.random.default_rng(7)
        self.left = rng.integers(0, 256, size=(6, 8, 3), dtype=np.uint8)
        self.cam = Camera(fx=500, fy=500, cx=3.5, cy=2.5, baseline_m=0.12)

    def test_stereo_pair(self):
        f = Frame.from_arrays(self.left, right=self.left[:, ::-1].copy(), camera=self.cam,
                              window=(1, 1, 4, 4))
        self.assertEqual((f.camera.width, f.camera.height), (8, 6))
        self.assertTrue(np.array_equal(png.decode_png(f.left).to_array(), self.left))
        self.assertTrue(np.array_equal(png.decode_png(f.right).to_array(), self.left[:, ::-1]))
        self.assertEqual(f.to_proto().window.w, 4)

    def test_disparity_as_png16_times_256_with_invalid_zero(self):
        d = np.full((6, 8), 12.5, dtype=np.float32)
        d[0, 0], d[0, 1], d[0, 2], d[0, 3] = np.nan, np.inf, 0.0, 1e-4
        f = Frame.from_arrays(self.left, disparity=d, camera=self.cam)
        values, size = grey16(f.disparity)
        self.assertEqual(size, (8, 6))
        self.assertEqual(values[:4], [0, 0, 0, 1])  # invalid -> 0; tiny but valid -> 1, not 0
        self.assertEqual(values[4], 3200)  # 12.5 * 256

    def test_disparity_that_does_not_fit_goes_as_float32(self):
        d = np.full((6, 8), -3.25, dtype=np.float64)  # negative: valid with doffs
        d[1, 1] = 0.0
        f = Frame.from_arrays(self.left, disparity=d, camera=self.cam)
        raw = np.frombuffer(f.disparity, dtype="<f4").reshape(6, 8)
        self.assertEqual(raw[0, 0], -3.25)
        self.assertTrue(math.isnan(raw[1, 1]))
        with self.assertRaisesRegex(ValueError, "f32"):
            Frame.from_arrays(self.left, disparity=d, camera=self.cam, map_encoding="png16")

    def test_depth_in_millimetres_or_float32(self):
        z = np.full((6, 8), 2.5, dtype=np.float32)
        z[2, 3] = -1.0
        values, _ = grey16(Frame.from_arrays(self.left, depth=z, camera=self.cam).depth)
        self.assertEqual(values[0], 2500)
        self.assertEqual(values[2 * 8 + 3], 0)
        f32 = Frame.from_arrays(self.left, depth=z, camera=self.cam, map_encoding="f32").depth
        self.assertEqual(len(f32), 6 * 8 * 4)
        far = np.full((6, 8), 80.0, dtype=np.float32)  # beyond 65.535 m: float32
        self.assertEqual(len(Frame.from_arrays(self.left, depth=far, camera=self.cam).depth), 192)

    def test_uint16_maps_are_taken_as_png_units(self):
        d = np.full((6, 8), 3200, dtype=np.uint16)
        values, _ = grey16(Frame.from_arrays(self.left, disparity=d, camera=self.cam).disparity)
        self.assertEqual(set(values), {3200})

    def test_wrong_arrays_are_refused(self):
        with self.assertRaisesRegex(ValueError, "uint8"):
            Frame.from_arrays(self.left.astype(np.float32), right=self.left, camera=self.cam)
        with self.assertRaisesRegex(ValueError, "HxW"):
            Frame.from_arrays(self.left, disparity=np.zeros((6, 8, 1), np.float32), camera=self.cam)
        with self.assertRaisesRegex(ValueError, "exactly one"):
            Frame.from_arrays(self.left, camera=self.cam)


if __name__ == "__main__":
    unittest.main()
