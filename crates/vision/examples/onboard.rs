//! A spatiogram built on board, as a robot would before sending it to the registry
//! as a prebuilt aspect (`POST /v1/landmarks`, gRPC `CreateLandmark`): only the
//! `vision` crate (and `spatiogram` through it) is needed — no async runtime, no
//! serialisation library, no network stack.
//!
//!     cargo run --release -p vision --example onboard                 # a rendered frame
//!     cargo run --release -p vision --example onboard -- \
//!         left.png right.png FX CX CY BASELINE_M X Y W H [--json]      # your own rectified pair
//!
//! Without arguments it renders robot A looking at the kiosk (the renderer is a
//! dev-dependency of this example only) and runs the same code path on the encoded
//! PNGs a camera driver would hand over. `--json` prints the spatiogram in the
//! SPEC §8 JSON shape, ready to send.

use std::fmt::Write as _;

use spatiogram::Spatiogram;
use vision::{
    spatiogram_of_frame, Camera, DecodeLimits, EncodedDepth, EncodedFrame, PipelineParams,
    RangePolicy, SgmParams, Window,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let positional: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let (left, right, camera, window) = match positional.as_slice() {
        [] => rendered_pair()?,
        [left, right, fx, cx, cy, baseline, x, y, w, h] => {
            let (left, right) = (std::fs::read(left)?, std::fs::read(right)?);
            let (width, height) = png_size(&left).ok_or("left must be a PNG")?;
            let camera = Camera {
                fx: fx.parse()?,
                fy: fx.parse()?,
                cx: cx.parse()?,
                cy: cy.parse()?,
                baseline_m: baseline.parse()?,
                doffs: 0.0,
                width,
                height,
            };
            let window = Window {
                x: x.parse()?,
                y: y.parse()?,
                w: w.parse()?,
                h: h.parse()?,
            };
            (left, right, camera, window)
        }
        _ => return Err("usage: onboard [LEFT RIGHT FX CX CY BASELINE_M X Y W H] [--json]".into()),
    };
    let frame = EncodedFrame {
        left: &left,
        depth: EncodedDepth::Right(&right),
        camera,
        window,
        pitch_rad: 0.0,
        roll_rad: 0.0,
        // the disparity range is found from the frame (SPEC §3.7)
        range: RangePolicy::Auto,
    };
    let started = std::time::Instant::now();
    let outcome = spatiogram_of_frame(
        &frame,
        &PipelineParams::default(),
        &SgmParams::default(),
        &DecodeLimits::default(),
    )?;
    let elapsed = started.elapsed();
    let (spatiogram, points) = (&outcome.spatiogram, &outcome.points);
    if json {
        println!("{}", to_json(spatiogram));
        return Ok(());
    }
    let r = points.report;
    println!(
        "{}×{} frame, window {}×{} at ({}, {}): {} of {} window pixels kept \
         ({} without depth, {} outside the depth slab), centre depth {:.2} m",
        camera.width,
        camera.height,
        window.w,
        window.h,
        window.x,
        window.y,
        r.kept,
        r.window_pixels,
        r.no_depth,
        r.outside_depth_slab,
        points.centre_depth_m
    );
    for (spec, channel) in spatiogram
        .scheme()
        .channels()
        .iter()
        .zip(spatiogram.channels())
    {
        let components: usize = channel
            .bins()
            .iter()
            .map(|b| b.mixture().components().len())
            .sum();
        println!(
            "  channel {}: {} occupied bins, {} Gaussians",
            spec.name,
            channel.bins().len(),
            components
        );
    }
    println!(
        "spatiogram {} built in {:.1} ms (decode + stereo matching + pipeline); --json prints it",
        spatiogram.scheme().name(),
        elapsed.as_secs_f64() * 1e3
    );
    Ok(())
}

type Pair = (Vec<u8>, Vec<u8>, Camera, Window);

/// Robot A's rendered view of the kiosk, encoded as the PNGs a camera would give.
fn rendered_pair() -> Result<Pair, Box<dyn std::error::Error>> {
    let preset = synth::CameraPreset::robot_a();
    let spec = synth::landmark("kiosk").ok_or("the catalogue has a kiosk")?;
    let scene = synth::Scene::new(&synth::Site::meadow(), &spec);
    let view = preset.view_of(30f64.to_radians(), &spec);
    let options = synth::RenderOptions {
        sensor: preset.sensor,
        ..synth::RenderOptions::default()
    };
    let frame = synth::render_stereo(&scene, &preset.rig, &view, &options)?;
    let window = frame.window.ok_or("the kiosk is in view")?;
    Ok((
        synth::encode::png_rgb(&frame.left),
        synth::encode::png_rgb(&frame.right),
        preset.rig.camera(),
        window,
    ))
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    let be = |at: usize| Some(u32::from_be_bytes(bytes.get(at..at + 4)?.try_into().ok()?));
    bytes
        .starts_with(b"\x89PNG\r\n\x1a\n")
        .then(|| Some((be(16)?, be(20)?)))
        .flatten()
}

/// The SPEC §8 JSON shape, written by hand (the core has no serialisation library).
fn to_json(s: &Spatiogram) -> String {
    let mut out = format!(
        "{{\"scheme\": \"{}\", \"points\": {}, \"channels\": [",
        s.scheme().name(),
        s.points()
    );
    for (c, (spec, channel)) in s.scheme().channels().iter().zip(s.channels()).enumerate() {
        let sep = if c > 0 { ", " } else { "" };
        let _ = write!(out, "{sep}{{\"name\": \"{}\", \"bins\": [", spec.name);
        for (b, bin) in channel.bins().iter().enumerate() {
            let sep = if b > 0 { ", " } else { "" };
            let _ = write!(
                out,
                "{sep}{{\"index\": {}, \"n\": {}, \"components\": [",
                bin.index(),
                bin.n()
            );
            for (k, comp) in bin.mixture().components().iter().enumerate() {
                let sep = if k > 0 { ", " } else { "" };
                let _ = write!(
                    out,
                    "{sep}{{\"weight\": {}, \"mean\": {:?}, \"cov\": {:?}}}",
                    comp.weight,
                    comp.gaussian.mean_array(),
                    comp.gaussian.cov_upper()
                );
            }
            out.push_str("]}");
        }
        out.push_str("]}");
    }
    out.push_str("]}");
    out
}
