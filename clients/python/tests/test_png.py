"""The PNG encoder, checked with an independent zlib-based reader."""

import struct
import unittest
import zlib

from landmark_registry_client import png

try:
    import numpy as np
except ImportError:  # the numpy extra is optional
    np = None


def read_png(data):
    """(width, height, bit_depth, colour_type, rows) with every CRC checked and the
    rows unfiltered (filters 0 and 2, the ones the encoder writes)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, []
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])
        assert zlib.crc32(tag + body) & 0xFFFFFFFF == crc, tag
        chunks.append((tag, body))
        pos += 12 + n
    assert [t for t, _ in chunks] == [b"IHDR", b"IDAT", b"IEND"], [t for t, _ in chunks]
    w, h, depth, ctype, comp, filt, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    assert (comp, filt, interlace) == (0, 0, 0)
    bpp = {0: 1, 2: 3}[ctype] * depth // 8
    raw = zlib.decompress(chunks[1][1])
    stride = w * bpp
    assert len(raw) == h * (stride + 1)
    rows, prev = [], bytes(stride)
    for r in range(h):
        kind, line = raw[r * (stride + 1)], bytearray(raw[r * (stride + 1) + 1:(r + 1) * (stride + 1)])
        if kind == 2:
            line = bytearray((a + b) & 0xFF for a, b in zip(line, prev))
        else:
            assert kind == 0, kind
        rows.append(bytes(line))
        prev = line
    return w, h, depth, ctype, b"".join(rows)


class EncodePngTest(unittest.TestCase):
    def test_rgb8_round_trip(self):
        w, h = 7, 5
        pixels = bytes((x * 31 + y * 7 + c) & 0xFF for y in range(h) for x in range(w) for c in range(3))
        self.assertEqual(read_png(png.encode_png(pixels, w, h, "rgb8")), (w, h, 8, 2, pixels))

    def test_grey16_round_trip_is_big_endian(self):
        values = [0, 1, 255, 256, 4660, 65535]
        pixels = b"".join(struct.pack(">H", v) for v in values)
        w, h, depth, ctype, out = read_png(png.encode_png(pixels, 3, 2, "grey16"))
        self.assertEqual((w, h, depth, ctype), (3, 2, 16, 0))
        self.assertEqual(list(struct.unpack(">6H", out)), values)

    def test_wrong_sizes_are_refused(self):
        with self.assertRaises(ValueError):
            png.encode_png(b"\x00" * 5, 2, 1, "rgb8")
        with self.assertRaises(ValueError):
            png.encode_png(b"", 0, 0, "rgb8")
        with self.assertRaises(ValueError):
            png.encode_png(b"\x00", 1, 1, "cmyk")

    def test_info_reads_the_header(self):
        data = png.encode_png(bytes(2 * 4 * 3), 4, 2, "rgb8")
        self.assertEqual(png.png_info(data), (4, 2, 8, 2))
        self.assertIsNone(png.png_info(b"\xff\xd8\xff jpeg"))

    def test_package_decoder_reads_every_filter(self):
        # a hand-filtered image: one row per filter type 0..4
        w, bpp = 4, 3
        rows = [bytes((r * 50 + i * 13) & 0xFF for i in range(w * bpp)) for r in range(5)]
        raw, prev = bytearray(), bytes(w * bpp)
        for kind, row in enumerate(rows):
            out = bytearray()
            for i, x in enumerate(row):
                a = row[i - bpp] if i >= bpp else 0
                b, c = prev[i], (prev[i - bpp] if i >= bpp else 0)
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                paeth = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                pred = [0, a, b, (a + b) >> 1, paeth][kind]
                out.append((x - pred) & 0xFF)
            raw += bytes([kind]) + out
            prev = row
        data = png._assemble(w, 5, 2, 8, bytes(raw), 6)
        decoded = png.decode_png(data)
        self.assertEqual((decoded.width, decoded.height, decoded.channels), (w, 5, 3))
        self.assertEqual(decoded.data, b"".join(rows))


@unittest.skipIf(np is None, "numpy not installed")
class PngFromArrayTest(unittest.TestCase):
    def test_rgb_array_round_trip(self):
        rng = np.random.default_rng(1)
        a = rng.integers(0, 256, size=(9, 11, 3), dtype=np.uint8)
        w, h, depth, ctype, out = read_png(png.png_from_array(a))
        self.assertEqual((w, h, depth, ctype), (11, 9, 8, 2))
        self.assertEqual(out, a.tobytes())
        self.assertTrue(np.array_equal(png.decode_png(png.png_from_array(a)).to_array(), a))

    def test_rgba_drops_alpha_and_grey8(self):
        a = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4)
        self.assertEqual(read_png(png.png_from_array(a))[4], a[:, :, :3].tobytes())
        g = np.arange(6, dtype=np.uint8).reshape(2, 3)
        self.assertEqual(read_png(png.png_from_array(g))[2:], (8, 0, g.tobytes()))

    def test_uint16_round_trip(self):
        a = (np.arange(5 * 6, dtype=np.uint32).reshape(5, 6) * 2000 % 65536).astype(np.uint16)
        w, h, depth, ctype, out = read_png(png.png_from_array(a))
        self.assertEqual((w, h, depth, ctype), (6, 5, 16, 0))
        self.assertTrue(np.array_equal(np.frombuffer(out, dtype=">u2").reshape(5, 6), a))
        self.assertTrue(np.array_equal(png.decode_png(png.png_from_array(a)).to_array(), a))

    def test_up_filter_compresses_smooth_maps(self):
        ramp = np.tile(np.arange(640, dtype=np.uint16) * 40, (480, 1))
        filtered = len(png.png_from_array(ramp))
        plain = len(png.encode_png(ramp.astype(">u2").tobytes(), 640, 480, "grey16"))
        self.assertLess(filtered, plain)

    def test_bad_arrays_are_refused(self):
        for bad in (np.zeros((2, 2), np.float32), np.zeros((2, 2, 2), np.uint8),
                    np.zeros((0, 3, 3), np.uint8)):
            with self.assertRaises(ValueError):
                png.png_from_array(bad)


if __name__ == "__main__":
    unittest.main()
