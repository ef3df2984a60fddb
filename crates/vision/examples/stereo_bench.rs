//! Times the SGM matcher on a PNG pair and writes the disparity map.
//!
//! ```text
//! stereo_bench LEFT.png RIGHT.png OUT.f32 [--runs N] [--threads T] [--disparities D]
//!              [--min-disparity M] [--paths 4|8] [--p1 P] [--p2 P] [--window WxH]
//!              [--uniqueness R] [--lr-max-diff PX] [--no-subpixel] [--no-median]
//!              [--speckle-window N] [--speckle-range PX]
//!              [--auto-range X,Y,W,H --fx PX --baseline M]
//! ```
//! Prints `{"median_ms":..,"min_ms":..,"runs":..}` on stdout; OUT gets `width * height`
//! little-endian `f32` disparities (NaN = invalid). Only matching is timed, after one warm-up.
//!
//! `--auto-range` times what the service does with a raw pair instead: the
//! disparity range found from the frame for the landmark's window (coarse pass,
//! then the window's range at full resolution, `vision::window_disparity` with
//! `RangePolicy::Auto`); `--disparities` is then ignored and the JSON also gives the
//! range searched.

use std::error::Error;
use std::time::Instant;

use vision::stereo::{rgb_to_gray, GrayImage, SgmMatcher, SgmParams};
use vision::{window_disparity, Camera, RangePolicy, RgbImage, Window};

fn load_rgb(path: &str) -> Result<RgbImage, Box<dyn Error>> {
    let rgb = image::open(path)?.to_rgb8();
    Ok(RgbImage {
        width: rgb.width(),
        height: rgb.height(),
        data: rgb.into_raw(),
    })
}

fn gray(rgb: &RgbImage) -> Result<Vec<u8>, Box<dyn Error>> {
    Ok(rgb_to_gray(
        &rgb.data,
        rgb.width as usize,
        rgb.height as usize,
    )?)
}

/// The landmark's window and the optics the automatic range needs.
#[derive(Default)]
struct AutoRange {
    window: Option<Window>,
    fx: f64,
    baseline_m: f64,
}

struct Args {
    paths: Vec<String>,
    runs: usize,
    params: SgmParams,
    auto: AutoRange,
}

fn parse_args(mut args: impl Iterator<Item = String>) -> Result<Args, Box<dyn Error>> {
    let mut positional = Vec::new();
    let mut auto = AutoRange::default();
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
            "--auto-range" => {
                let v: Vec<u32> = value()?
                    .split(',')
                    .map(str::parse)
                    .collect::<Result<_, _>>()?;
                let [x, y, w, h] = v[..] else {
                    return Err("--auto-range wants X,Y,W,H".into());
                };
                auto.window = Some(Window { x, y, w, h });
            }
            "--fx" => auto.fx = value()?.parse()?,
            "--baseline" => auto.baseline_m = value()?.parse()?,
            flag if flag.starts_with("--") => return Err(format!("unknown flag {flag}").into()),
            _ => positional.push(arg),
        }
    }
    if positional.len() != 3 || runs == 0 {
        return Err("usage: stereo_bench LEFT.png RIGHT.png OUT.f32 [--runs N>0] [options]".into());
    }
    Ok(Args {
        paths: positional,
        runs,
        params,
        auto,
    })
}

/// Runs `compute` once to warm up, then `runs` timed times: (last output, sorted ms).
fn timed<T>(
    runs: usize,
    mut compute: impl FnMut() -> Result<T, Box<dyn Error>>,
) -> Result<(T, Vec<f64>), Box<dyn Error>> {
    let mut out = compute()?; // warm-up: buffers and pool
    let mut times_ms = Vec::with_capacity(runs);
    for _ in 0..runs {
        let start = Instant::now();
        out = compute()?;
        times_ms.push(start.elapsed().as_secs_f64() * 1e3);
    }
    times_ms.sort_by(f64::total_cmp);
    Ok((out, times_ms))
}

fn main() -> Result<(), Box<dyn Error>> {
    let Args {
        paths,
        runs,
        params,
        auto,
    } = parse_args(std::env::args().skip(1))?;
    let (left, right) = (load_rgb(&paths[0])?, load_rgb(&paths[1])?);
    let (width, height) = (left.width as usize, left.height as usize);
    let (disparity, times_ms, range) = if let Some(window) = auto.window {
        let camera = Camera {
            fx: auto.fx,
            fy: auto.fx,
            cx: (width as f64 - 1.0) * 0.5,
            cy: (height as f64 - 1.0) * 0.5,
            baseline_m: auto.baseline_m,
            doffs: 0.0,
            width: left.width,
            height: left.height,
        };
        camera.validate(true)?;
        let ((disparity, report), times_ms) = timed(runs, || {
            Ok(window_disparity(
                &left,
                &right,
                &camera,
                window,
                &params,
                RangePolicy::Auto,
            )?)
        })?;
        let range = format!(
            ",\"min_disparity\":{},\"num_disparities\":{},\"matched_pixels\":{}",
            report.min_disparity, report.num_disparities, report.matched_pixels
        );
        (disparity, times_ms, range)
    } else {
        let (lg, rg) = (gray(&left)?, gray(&right)?);
        let left = GrayImage::new(width, height, &lg)?;
        let right = GrayImage::new(right.width as usize, right.height as usize, &rg)?;
        let mut matcher = SgmMatcher::new(params)?;
        let (disparity, times_ms) = timed(runs, || Ok(matcher.compute(&left, &right)?))?;
        (disparity.data, times_ms, String::new())
    };
    let median = if runs % 2 == 1 {
        times_ms[runs / 2]
    } else {
        (times_ms[runs / 2 - 1] + times_ms[runs / 2]) / 2.0
    };

    let bytes: Vec<u8> = disparity.iter().flat_map(|d| d.to_le_bytes()).collect();
    std::fs::write(&paths[2], bytes)?;
    println!(
        "{{\"median_ms\":{median:.3},\"min_ms\":{:.3},\"runs\":{runs},\"width\":{width},\"height\":{height}{range}}}",
        times_ms[0]
    );
    Ok(())
}
