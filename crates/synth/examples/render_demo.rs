//! Renders catalogue landmarks around the compass for both fleet cameras and writes
//! PNGs (left, right, false-colour disparity) plus two contact sheets.
//!
//!     cargo run --release --example render_demo -- OUT_DIR [--supersample]

use std::path::{Path, PathBuf};
use std::time::Instant;

use synth::{
    catalog, landmark, render_stereo, CameraPreset, RenderOptions, RgbImage, Scene, Site,
    StereoFrame, Window,
};

const DEMO_LANDMARKS: [&str; 4] = ["beacon_tower", "bench_mirrored", "cairn", "snowman"];
const AZIMUTHS_DEG: [f64; 4] = [0.0, 90.0, 180.0, 270.0];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out_dir = PathBuf::from(
        args.next()
            .ok_or("usage: render_demo OUT_DIR [--supersample]")?,
    );
    let supersample = args.any(|a| a == "--supersample");
    std::fs::create_dir_all(&out_dir)?;

    // Robot A works at the meadow, robot B at the quarry: the same landmarks at two sites.
    let crews = [
        (CameraPreset::robot_a(), Site::meadow()),
        (CameraPreset::robot_b(), Site::quarry()),
    ];
    let mut sheet = Vec::new();
    let mut timings_ms = Vec::new();
    for (preset, site) in &crews {
        let options = RenderOptions {
            supersample,
            shadows: true,
            sensor: preset.sensor,
        };
        for name in DEMO_LANDMARKS {
            let spec = landmark(name).ok_or("unknown landmark")?;
            let scene = Scene::new(site, &spec);
            for azimuth_deg in AZIMUTHS_DEG {
                let view = preset.view_of(azimuth_deg.to_radians(), &spec);
                let start = Instant::now();
                let frame = render_stereo(&scene, &preset.rig, &view, &options)?;
                timings_ms.push(start.elapsed().as_secs_f64() * 1e3);
                let stem = format!(
                    "{}_{}_{}_az{:03}",
                    preset.name, site.name, name, azimuth_deg as u32
                );
                save(&frame.left, &out_dir.join(format!("{stem}_left.png")))?;
                save(&frame.right, &out_dir.join(format!("{stem}_right.png")))?;
                save(
                    &false_colour_disparity(&frame),
                    &out_dir.join(format!("{stem}_disp.png")),
                )?;
                sheet.push(with_window(&frame));
            }
        }
    }
    save(
        &tile(&sheet, AZIMUTHS_DEG.len(), 2),
        &out_dir.join("contact_sheet.png"),
    )?;

    // Every catalogue entry from one oblique view, to compare the lookalikes.
    let preset = CameraPreset::robot_a();
    let options = RenderOptions {
        supersample,
        shadows: true,
        sensor: preset.sensor,
    };
    let mut catalog_tiles = Vec::new();
    for spec in catalog() {
        let view = preset.view_of(30f64.to_radians(), &spec);
        let frame = render_stereo(
            &Scene::new(&Site::yard(), &spec),
            &preset.rig,
            &view,
            &options,
        )?;
        catalog_tiles.push(with_window(&frame));
    }
    save(
        &tile(&catalog_tiles, 4, 2),
        &out_dir.join("catalog_sheet.png"),
    )?;

    timings_ms.sort_by(f64::total_cmp);
    let mean = timings_ms.iter().sum::<f64>() / timings_ms.len() as f64;
    println!(
        "{} stereo frames of 640x480 (left + right{}), {} rayon threads: mean {:.1} ms, median {:.1} ms, max {:.1} ms",
        timings_ms.len(),
        if supersample { ", 2x2 supersampled" } else { "" },
        rayon::current_num_threads(),
        mean,
        timings_ms[timings_ms.len() / 2],
        timings_ms[timings_ms.len() - 1],
    );
    println!("wrote PNGs to {}", out_dir.display());
    Ok(())
}

fn save(image: &RgbImage, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let buffer = image::RgbImage::from_raw(image.width, image.height, image.data.clone())
        .ok_or("image buffer size mismatch")?;
    buffer.save(path)?;
    Ok(())
}

/// Disparity mapped blue (far) → red (near) over the frame's own range; black = none.
fn false_colour_disparity(frame: &StereoFrame) -> RgbImage {
    let valid = frame.disparity.iter().copied().filter(|d| d.is_finite());
    let (lo, hi) = valid.fold((f32::MAX, f32::MIN), |(lo, hi), d| (lo.min(d), hi.max(d)));
    let stops: [[f32; 3]; 5] = [
        [0.1, 0.1, 0.6],
        [0.0, 0.7, 0.9],
        [0.2, 0.8, 0.2],
        [0.95, 0.85, 0.1],
        [0.85, 0.1, 0.05],
    ];
    let data = frame
        .disparity
        .iter()
        .flat_map(|&d| {
            if !d.is_finite() {
                return [0, 0, 0];
            }
            let t = if hi > lo { (d - lo) / (hi - lo) } else { 0.0 } * (stops.len() - 1) as f32;
            let i = (t.floor() as usize).min(stops.len() - 2);
            let f = t - i as f32;
            std::array::from_fn(|c| ((stops[i][c] * (1.0 - f) + stops[i + 1][c] * f) * 255.0) as u8)
        })
        .collect();
    RgbImage {
        width: frame.rig.width,
        height: frame.rig.height,
        data,
    }
}

/// The left image with the ground-truth window outlined in magenta.
fn with_window(frame: &StereoFrame) -> RgbImage {
    let mut image = frame.left.clone();
    if let Some(Window { x, y, w, h }) = frame.window {
        let width = image.width as usize;
        let mut paint = |u: u32, v: u32| {
            let i = 3 * (v as usize * width + u as usize);
            image.data[i..i + 3].copy_from_slice(&[255, 0, 255]);
        };
        for u in x..x + w {
            paint(u, y);
            paint(u, y + h - 1);
        }
        for v in y..y + h {
            paint(x, v);
            paint(x + w - 1, v);
        }
    }
    image
}

/// Tiles equally sized images `columns` per row, each downscaled by `shrink` (box filter).
fn tile(images: &[RgbImage], columns: usize, shrink: u32) -> RgbImage {
    let (w, h) = (images[0].width / shrink, images[0].height / shrink);
    let rows = images.len().div_ceil(columns);
    let sheet_w = w as usize * columns;
    let mut data = vec![0u8; sheet_w * h as usize * rows * 3];
    for (n, image) in images.iter().enumerate() {
        let (ox, oy) = ((n % columns) * w as usize, (n / columns) * h as usize);
        for v in 0..h {
            for u in 0..w {
                for c in 0..3 {
                    let mut sum = 0u32;
                    for dv in 0..shrink {
                        for du in 0..shrink {
                            let i = 3
                                * ((v * shrink + dv) as usize * image.width as usize
                                    + (u * shrink + du) as usize);
                            sum += u32::from(image.data[i + c]);
                        }
                    }
                    let o = 3 * ((oy + v as usize) * sheet_w + ox + u as usize) + c;
                    data[o] = (sum / (shrink * shrink)) as u8;
                }
            }
        }
    }
    RgbImage {
        width: sheet_w as u32,
        height: h * rows as u32,
        data,
    }
}
