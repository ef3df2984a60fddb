//! Times the SGM matcher on a PNG pair and writes the disparity map.
//!
//! ```text
//! stereo_bench LEFT.png RIGHT.png OUT.f32 [--runs N] [--threads T] [--disparities D]
//!              [--min-disparity M] [--paths 4|8] [--p1 P] [--p2 P] [--window WxH]
//!              [--uniqueness R] [--lr-max-diff PX] [--no-subpixel] [--no-median]
//!              [--speckle-window N] [--speckle-range PX]
//! ```
//! Prints `{"median_ms":..,"min_ms":..,"runs":..}` on stdout; OUT gets `width * height`
//! little-endian `f32` disparities (NaN = invalid). Only matching is timed, after one warm-up.

use std::error::Error;
use std::time::Instant;

use vision::stereo::{rgb_to_gray, GrayImage, SgmMatcher, SgmParams};

fn load_gray(path: &str) -> Result<(Vec<u8>, usize, usize), Box<dyn Error>> {
    let rgb = image::open(path)?.to_rgb8();
    let (width, height) = (rgb.width() as usize, rgb.height() as usize);
    Ok((rgb_to_gray(rgb.as_raw(), width, height)?, width, height))
}

fn parse_args(
    mut args: impl Iterator<Item = String>,
) -> Result<(Vec<String>, usize, SgmParams), Box<dyn Error>> {
    let mut positional = Vec::new();
    let mut runs = 30;
    let mut params = SgmParams {
        threads: 2,
        ..SgmParams::default()
    };
    while let Some(arg) = args.next() {
        let mut value = || args.next().ok_or_else(|| format!("{arg} needs a value"));
        match arg.as_str() {
            "--runs" => runs = value()?.parse()?,
            "--threads" => params.threads = value()?.parse()?,
            "--disparities" => params.num_disparities = value()?.parse()?,
            "--min-disparity" => params.min_disparity = value()?.parse()?,
            "--paths" => params.paths = value()?.parse()?,
            "--p1" => params.p1 = value()?.parse()?,
            "--p2" => params.p2 = value()?.parse()?,
            "--window" => {
                let text = value()?;
                let (w, h) = text.split_once('x').ok_or("--window wants WxH")?;
                params.census_window = (w.parse()?, h.parse()?);
            }
            "--uniqueness" => params.uniqueness_ratio = value()?.parse()?,
            "--lr-max-diff" => params.lr_max_diff = value()?.parse()?,
            "--no-subpixel" => params.subpixel = false,
            "--no-median" => params.median_filter = false,
            "--speckle-window" => params.speckle_window = value()?.parse()?,
            "--speckle-range" => params.speckle_range = value()?.parse()?,
            flag if flag.starts_with("--") => return Err(format!("unknown flag {flag}").into()),
            _ => positional.push(arg),
        }
    }
    if positional.len() != 3 || runs == 0 {
        return Err("usage: stereo_bench LEFT.png RIGHT.png OUT.f32 [--runs N>0] [options]".into());
    }
    Ok((positional, runs, params))
}

fn main() -> Result<(), Box<dyn Error>> {
    let (paths, runs, params) = parse_args(std::env::args().skip(1))?;
    let (left, width, height) = load_gray(&paths[0])?;
    let (right, right_width, right_height) = load_gray(&paths[1])?;
    let left = GrayImage::new(width, height, &left)?;
    let right = GrayImage::new(right_width, right_height, &right)?;

    let mut matcher = SgmMatcher::new(params)?;
    let mut disparity = matcher.compute(&left, &right)?; // warm-up: buffers and pool
    let mut times_ms = Vec::with_capacity(runs);
    for _ in 0..runs {
        let start = Instant::now();
        disparity = matcher.compute(&left, &right)?;
        times_ms.push(start.elapsed().as_secs_f64() * 1e3);
    }
    times_ms.sort_by(f64::total_cmp);
    let median = if runs % 2 == 1 {
        times_ms[runs / 2]
    } else {
        (times_ms[runs / 2 - 1] + times_ms[runs / 2]) / 2.0
    };

    let bytes: Vec<u8> = disparity
        .data
        .iter()
        .flat_map(|d| d.to_le_bytes())
        .collect();
    std::fs::write(&paths[2], bytes)?;
    println!(
        "{{\"median_ms\":{median:.3},\"min_ms\":{:.3},\"runs\":{runs},\"width\":{width},\"height\":{height}}}",
        times_ms[0]
    );
    Ok(())
}
