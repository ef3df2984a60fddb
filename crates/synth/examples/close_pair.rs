//! Renders one landmark close to a wide-baseline rig, so that its disparities run
//! past 64, and writes what the stereo benchmark against OpenCV needs:
//!
//!     cargo run --release -p synth --example close_pair -- OUT_DIR
//!         [--landmark NAME] [--focal PX] [--baseline M] [--distance M] [--azimuth DEG]
//!
//! OUT_DIR gets `left.png`, `right.png`, `gt.f32` (little-endian `f32` per pixel:
//! the ground-truth disparity on the landmark, NaN elsewhere, so scores count the
//! landmark only) and `meta.json` (the camera and the landmark's window).

use std::path::PathBuf;

use synth::encode::png_rgb;
use synth::{landmark, render_stereo, CameraMix, CameraPreset, RenderOptions, Scene, Sensor, Site};
use synth::{StereoRig, ViewPose};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut out_dir: Option<PathBuf> = None;
    let (mut name, mut focal, mut baseline) = ("barrels".to_owned(), 700.0, 0.18);
    let (mut distance, mut azimuth_deg) = (1.0, 30.0_f64);
    while let Some(arg) = args.next() {
        let mut value = || args.next().ok_or(format!("{arg} needs a value"));
        match arg.as_str() {
            "--landmark" => name = value()?,
            "--focal" => focal = value()?.parse()?,
            "--baseline" => baseline = value()?.parse()?,
            "--distance" => distance = value()?.parse()?,
            "--azimuth" => azimuth_deg = value()?.parse()?,
            flag if flag.starts_with("--") => return Err(format!("unknown flag {flag}").into()),
            _ => out_dir = Some(PathBuf::from(arg)),
        }
    }
    let out_dir = out_dir.ok_or("usage: close_pair OUT_DIR [--landmark NAME] [--focal PX] ...")?;
    std::fs::create_dir_all(&out_dir)?;

    let spec = landmark(&name).ok_or_else(|| format!("no landmark {name} in the catalogue"))?;
    let sensor = Sensor {
        noise_sigma: 2.0,
        seed: 0xC105E,
        ..Sensor::default()
    };
    let mix = CameraMix {
        preset: CameraPreset {
            name: "close",
            rig: StereoRig::centred(focal, baseline, 1024, 768),
            sensor,
            distance: 0.0,
            height: 0.0,
        },
        distances_m: (distance, distance),
    };
    // No nearer than keeps the whole landmark in view.
    let preset = mix.placed(&spec, 0.0, 0.6);
    let view: ViewPose = preset.view_of(azimuth_deg.to_radians(), &spec);
    let options = RenderOptions {
        sensor,
        ..RenderOptions::default()
    };
    let frame = render_stereo(
        &Scene::new(&Site::meadow(), &spec),
        &preset.rig,
        &view,
        &options,
    )?;
    let window = frame.window.ok_or("the landmark is not in view")?;

    let gt: Vec<f32> = frame
        .disparity
        .iter()
        .zip(&frame.landmark_mask)
        .map(|(&d, &on)| if on { d } else { f32::NAN })
        .collect();
    let mut on: Vec<f32> = gt.iter().copied().filter(|d| d.is_finite()).collect();
    on.sort_by(f32::total_cmp);
    let (lo, median, hi) = (on[0], on[on.len() / 2], on[on.len() - 1]);

    std::fs::write(out_dir.join("left.png"), png_rgb(&frame.left))?;
    std::fs::write(out_dir.join("right.png"), png_rgb(&frame.right))?;
    let bytes: Vec<u8> = gt.iter().flat_map(|d| d.to_le_bytes()).collect();
    std::fs::write(out_dir.join("gt.f32"), bytes)?;
    let rig = preset.rig;
    let meta = format!(
        "{{\"landmark\":\"{name}\",\"distance_m\":{:.3},\"width\":{},\"height\":{},\"fx\":{},\"fy\":{},\
         \"cx\":{},\"cy\":{},\"baseline_m\":{},\"window\":[{},{},{},{}],\
         \"disparity\":{{\"min\":{lo:.2},\"median\":{median:.2},\"max\":{hi:.2}}}}}\n",
        preset.distance,
        rig.width,
        rig.height,
        rig.fx,
        rig.fy,
        rig.cx,
        rig.cy,
        rig.baseline,
        window.x,
        window.y,
        window.w,
        window.h
    );
    std::fs::write(out_dir.join("meta.json"), &meta)?;
    print!("{meta}");
    Ok(())
}
