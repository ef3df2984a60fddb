//! Rendered frames as the files a robot would send: RGB PNG and KITTI-style
//! 16-bit disparity PNG (d·256, 0 = invalid).

use std::io::Cursor;

use super::RgbImage;

pub fn png_rgb(img: &RgbImage) -> Vec<u8> {
    let mut out = Vec::new();
    if let Some(buf) = image::RgbImage::from_raw(img.width, img.height, img.data.clone()) {
        // Encoding an in-memory buffer of the right size cannot fail.
        let _ = buf.write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png);
    }
    out
}

pub fn png_disparity(disparity: &[f32], width: u32, height: u32) -> Vec<u8> {
    let values: Vec<u16> = disparity
        .iter()
        .map(|&d| {
            if d.is_finite() && d > 0.0 {
                (d * 256.0).round().min(65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    let mut out = Vec::new();
    if let Some(buf) =
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(width, height, values)
    {
        let _ = image::DynamicImage::ImageLuma16(buf)
            .write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png);
    }
    out
}
