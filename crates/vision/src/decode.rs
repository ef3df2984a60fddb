//! Decoding the encodings of SPEC §2 from bytes handed to us (no file I/O here).
//!
//! - colour: RGB8 PNG or JPEG (grey or RGBA PNGs are converted; alpha is dropped);
//! - disparity: 16-bit greyscale PNG holding `d·256` (KITTI, 0 = invalid) or raw
//!   little-endian float32, one per pixel (0, NaN, ±inf = invalid);
//! - depth: 16-bit greyscale PNG in millimetres (0 = invalid) or raw little-endian
//!   float32 metres (non-finite or ≤ 0 = invalid).
//!
//! Maps come back as `Vec<f32>` with NaN for invalid pixels. Dimensions are checked
//! against [`DecodeLimits`] from the header before any pixel is decoded.

use std::io::Cursor;

use image::{DynamicImage, ImageFormat, ImageReader};

use super::image::RgbImage;
use super::{Result, VisionError};

/// Caps on decoded images (configurable per deployment).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeLimits {
    pub max_width: u32,
    pub max_height: u32,
    pub max_pixels: u64,
}

impl Default for DecodeLimits {
    fn default() -> Self {
        Self {
            max_width: super::camera::MAX_IMAGE_SIDE,
            max_height: super::camera::MAX_IMAGE_SIDE,
            // 16 Mpx: above every stereo camera a robot carries (a 4096 × 4096
            // pair), and a frame's working set (~96 B/px) within a few GiB
            max_pixels: 16 * 1024 * 1024,
        }
    }
}

impl DecodeLimits {
    /// Refuse an image of `width` × `height` above the limits (or empty).
    pub fn check(&self, field: &str, width: u64, height: u64) -> Result<()> {
        if width > u64::from(self.max_width)
            || height > u64::from(self.max_height)
            || width * height > self.max_pixels
        {
            return Err(VisionError::TooLarge {
                field: field.to_string(),
                width,
                height,
                max_width: self.max_width,
                max_height: self.max_height,
                max_pixels: self.max_pixels,
            });
        }
        if width == 0 || height == 0 {
            return Err(VisionError::invalid(field, "image has no pixels"));
        }
        Ok(())
    }
}

const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";

/// The width and height of a PNG or JPEG from its header, without decoding it
/// (what a frame's memory budget is reserved from).
pub fn image_size(field: &str, bytes: &[u8]) -> Result<(u32, u32)> {
    ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| VisionError::decode(field, e.to_string()))?
        .into_dimensions()
        .map_err(|e| VisionError::decode(field, e.to_string()))
}

fn decode_image(
    field: &str,
    bytes: &[u8],
    limits: &DecodeLimits,
    allowed: &[ImageFormat],
) -> Result<DynamicImage> {
    let reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| VisionError::decode(field, e.to_string()))?;
    let format = reader
        .format()
        .filter(|f| allowed.contains(f))
        .ok_or_else(|| {
            let names: Vec<&str> = allowed.iter().map(|f| f.extensions_str()[0]).collect();
            VisionError::decode(field, format!("not a {} image", names.join(" or ")))
        })?;
    let (w, h) = ImageReader::with_format(Cursor::new(bytes), format)
        .into_dimensions()
        .map_err(|e| VisionError::decode(field, e.to_string()))?;
    limits.check(field, u64::from(w), u64::from(h))?;
    let mut reader = ImageReader::with_format(Cursor::new(bytes), format);
    let mut caps = image::Limits::default();
    caps.max_image_width = Some(limits.max_width);
    caps.max_image_height = Some(limits.max_height);
    caps.max_alloc = Some(limits.max_pixels.saturating_mul(8));
    reader.limits(caps);
    reader
        .decode()
        .map_err(|e| VisionError::decode(field, e.to_string()))
}

/// An RGB8 image from PNG or JPEG bytes.
pub fn decode_rgb(field: &str, bytes: &[u8], limits: &DecodeLimits) -> Result<RgbImage> {
    let img = decode_image(field, bytes, limits, &[ImageFormat::Png, ImageFormat::Jpeg])?;
    let rgb = img.to_rgb8();
    Ok(RgbImage {
        width: rgb.width(),
        height: rgb.height(),
        data: rgb.into_raw(),
    })
}

/// A 16-bit greyscale PNG as raw values, with its size.
fn decode_png16(field: &str, bytes: &[u8], limits: &DecodeLimits) -> Result<(u32, u32, Vec<u16>)> {
    match decode_image(field, bytes, limits, &[ImageFormat::Png])? {
        DynamicImage::ImageLuma16(buf) => Ok((buf.width(), buf.height(), buf.into_raw())),
        other => Err(VisionError::decode(
            field,
            format!("expected a 16-bit greyscale PNG, got {:?}", other.color()),
        )),
    }
}

fn decode_f32(field: &str, bytes: &[u8], width: u32, height: u32) -> Result<Vec<f32>> {
    let expected = width as usize * height as usize * 4;
    if bytes.len() != expected {
        return Err(VisionError::decode(
            field,
            format!(
                "raw float32 needs {expected} bytes for {width}×{height}, got {} (or send a 16-bit PNG)",
                bytes.len()
            ),
        ));
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}

/// The two per-pixel maps of SPEC §2 and how their encodings read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapKind {
    /// Pixels; PNG holds `d·256`; float32 0, NaN and ±inf are invalid.
    Disparity,
    /// Metres; PNG holds millimetres; float32 non-finite or ≤ 0 is invalid.
    Depth,
}

impl MapKind {
    fn png_scale(self) -> f32 {
        match self {
            MapKind::Disparity => 1.0 / 256.0,
            MapKind::Depth => 1.0 / 1000.0,
        }
    }

    fn valid(self, v: f32) -> bool {
        v.is_finite()
            && match self {
                // a negative disparity can be valid with doffs: the camera decides
                MapKind::Disparity => v != 0.0,
                MapKind::Depth => v > 0.0,
            }
    }
}

/// Decode a map for a `width × height` left image: 16-bit PNG or raw float32,
/// told apart by the PNG signature. Invalid pixels come back as NaN.
pub fn decode_map(
    kind: MapKind,
    field: &str,
    bytes: &[u8],
    width: u32,
    height: u32,
    limits: &DecodeLimits,
) -> Result<Vec<f32>> {
    if bytes.starts_with(PNG_MAGIC) {
        let (w, h, raw) = decode_png16(field, bytes, limits)?;
        ensure_size(field, w, h, width, height)?;
        let scale = kind.png_scale();
        Ok(raw
            .into_iter()
            .map(|v| {
                if v == 0 {
                    f32::NAN
                } else {
                    f32::from(v) * scale
                }
            })
            .collect())
    } else {
        limits.check(field, u64::from(width), u64::from(height))?;
        Ok(decode_f32(field, bytes, width, height)?
            .into_iter()
            .map(|v| if kind.valid(v) { v } else { f32::NAN })
            .collect())
    }
}

/// Error unless a decoded map or image has the expected size.
pub fn ensure_size(field: &str, w: u32, h: u32, width: u32, height: u32) -> Result<()> {
    if (w, h) == (width, height) {
        Ok(())
    } else {
        Err(VisionError::invalid(
            field,
            format!("is {w}×{h} but the left image and camera are {width}×{height}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{ImageBuffer, Luma, Rgb};

    fn png_rgb(w: u32, h: u32) -> Vec<u8> {
        let img: ImageBuffer<Rgb<u8>, Vec<u8>> =
            ImageBuffer::from_fn(w, h, |x, y| Rgb([x as u8, y as u8, 7]));
        let mut out = Vec::new();
        DynamicImage::ImageRgb8(img)
            .write_to(&mut Cursor::new(&mut out), ImageFormat::Png)
            .unwrap();
        out
    }

    fn png16(w: u32, h: u32, f: impl Fn(u32, u32) -> u16) -> Vec<u8> {
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_fn(w, h, |x, y| Luma([f(x, y)]));
        let mut out = Vec::new();
        DynamicImage::ImageLuma16(img)
            .write_to(&mut Cursor::new(&mut out), ImageFormat::Png)
            .unwrap();
        out
    }

    #[test]
    fn rgb_png_round_trips() {
        let img = decode_rgb("left", &png_rgb(5, 3), &DecodeLimits::default()).unwrap();
        assert_eq!((img.width, img.height), (5, 3));
        assert_eq!(img.pixel(4, 2), Some([4, 2, 7]));
    }

    #[test]
    fn disparity_png16_is_kitti_scaled_and_zero_is_invalid() {
        let bytes = png16(4, 2, |x, _| (x * 256 + 128) as u16);
        let d = decode_map(
            MapKind::Disparity,
            "disparity",
            &bytes,
            4,
            2,
            &DecodeLimits::default(),
        )
        .unwrap();
        assert!(d[0] == 0.5 && d[3] == 3.5);
        let bytes = png16(4, 2, |_, _| 0);
        assert!(decode_map(
            MapKind::Disparity,
            "disparity",
            &bytes,
            4,
            2,
            &DecodeLimits::default()
        )
        .unwrap()
        .iter()
        .all(|v| v.is_nan()));
    }

    #[test]
    fn raw_float_maps_mark_invalid_values() {
        let values = [1.5f32, 0.0, f32::NAN, f32::INFINITY, -2.0, 3.0];
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let d = decode_map(
            MapKind::Disparity,
            "disparity",
            &bytes,
            3,
            2,
            &DecodeLimits::default(),
        )
        .unwrap();
        assert_eq!(d[0], 1.5);
        assert!(d[1].is_nan() && d[2].is_nan() && d[3].is_nan());
        assert_eq!(d[4], -2.0);
        let z = decode_map(
            MapKind::Depth,
            "depth",
            &bytes,
            3,
            2,
            &DecodeLimits::default(),
        )
        .unwrap();
        assert_eq!(z[0], 1.5);
        assert!(z[1].is_nan() && z[4].is_nan());
        let mm = png16(2, 1, |x, _| if x == 0 { 0 } else { 2500 });
        let z = decode_map(MapKind::Depth, "depth", &mm, 2, 1, &DecodeLimits::default()).unwrap();
        assert!(z[0].is_nan() && (z[1] - 2.5).abs() < 1e-6);
    }

    #[test]
    fn bad_input_is_rejected_with_the_field_name() {
        let limits = DecodeLimits::default();
        let e = decode_rgb("left", b"not an image", &limits).unwrap_err();
        assert!(
            matches!(e, VisionError::Decode { ref field, .. } if field == "left"),
            "{e}"
        );
        let mut truncated = png_rgb(64, 64);
        truncated.truncate(truncated.len() / 2);
        assert_eq!(
            decode_rgb("right", &truncated, &limits)
                .unwrap_err()
                .field(),
            Some("right")
        );
        let small = DecodeLimits {
            max_width: 16,
            max_height: 16,
            max_pixels: 256,
        };
        assert!(matches!(
            decode_rgb("left", &png_rgb(32, 8), &small),
            Err(VisionError::TooLarge { .. })
        ));
        let e = decode_map(
            MapKind::Disparity,
            "disparity",
            &png16(3, 3, |_, _| 1),
            4,
            3,
            &limits,
        )
        .unwrap_err();
        assert_eq!(e.field(), Some("disparity"));
        let e = decode_map(
            MapKind::Disparity,
            "disparity",
            &png_rgb(4, 3),
            4,
            3,
            &limits,
        )
        .unwrap_err();
        assert!(e.to_string().contains("16-bit"), "{e}");
        let e = decode_map(MapKind::Depth, "depth", &[0u8; 7], 4, 3, &limits).unwrap_err();
        assert_eq!(e.field(), Some("depth"));
    }
}
