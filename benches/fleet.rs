//! A fleet mapping a site through the registry (issue 27; results in
//! BENCHMARKS.md, "Fusion over a fleet's life"): every catalogue landmark seen
//! by robot A at the meadow from 0°, 45°, … and by robot B at the quarry (another
//! camera, other light) from the 8 azimuths in between, sent as raw stereo pairs
//! with the service defaults.
//! - `map [--poses]`: all 256 frames in `mode: auto`, in a seeded random order,
//!   nothing else known (or with the robots' map poses, landmarks 8 m apart):
//!   the pairwise precision and recall of the entries against the truth.
//! - `yaw`: each landmark enrolled from robot A's views (known yaws), then robot
//!   B's views fused with no yaw: the stored yaws' error, and recognition of
//!   robot A's in-between views before and after those fusions.
//!
//! `cargo bench --bench fleet -- map [--poses] [--threshold T --margin M …]`,
//! `cargo bench --bench fleet -- yaw`

use std::time::Instant;

use landmark_registry::domain::Pose;
use landmark_registry::registry::{
    DepthSource, Frame, IngestFrameRequest, ParamOverrides, Probe, ProvenanceInput, QueryRequest,
    Registry, RegistryConfig,
};
use synth::encode::png_rgb;
use synth::{catalog, render_stereo, CameraPreset, LandmarkSpec, RenderOptions, Scene, Site};

/// One rendered view: which landmark, from where, by which robot, as a frame.
struct View {
    landmark: usize,
    azimuth_deg: f64,
    robot: &'static str,
    frame: Frame,
    distance: f64,
}

fn render(
    spec: &LandmarkSpec,
    site: &Site,
    preset: &CameraPreset,
    azimuth_deg: f64,
) -> Option<Frame> {
    let scene = Scene::new(site, spec);
    let view = preset.view_of(azimuth_deg.to_radians(), spec);
    let options = RenderOptions {
        sensor: preset.sensor,
        ..RenderOptions::default()
    };
    let frame = render_stereo(&scene, &preset.rig, &view, &options).ok()?;
    Some(Frame {
        left: png_rgb(&frame.left),
        depth: DepthSource::Right(png_rgb(&frame.right)),
        camera: Some(frame.rig.camera()),
        sensor_id: None,
        window: frame.window?,
        pitch_deg: frame.pitch_rad.to_degrees(),
        roll_deg: 0.0,
        params: ParamOverrides::default(),
    })
}

/// Robot A's views at `a_offset` + 45°·k and robot B's at `b_offset` + 45°·k
/// (none of a robot without its offset).
fn views(a_offset: Option<f64>, b_offset: Option<f64>) -> Vec<View> {
    let started = Instant::now();
    let mut out = Vec::new();
    let mut crews = Vec::new();
    if let Some(a) = a_offset {
        crews.push(("robot-a", CameraPreset::robot_a(), Site::meadow(), a));
    }
    if let Some(b) = b_offset {
        crews.push(("robot-b", CameraPreset::robot_b(), Site::quarry(), b));
    }
    for (landmark, spec) in catalog().iter().enumerate() {
        for (robot, preset, site, offset) in &crews {
            for k in 0..8 {
                let azimuth_deg = offset + 45.0 * f64::from(k);
                if let Some(frame) = render(spec, site, preset, azimuth_deg) {
                    out.push(View {
                        landmark,
                        azimuth_deg,
                        robot,
                        frame,
                        distance: preset.distance,
                    });
                }
            }
        }
    }
    eprintln!(
        "{} views rendered in {:.0} s",
        out.len(),
        started.elapsed().as_secs_f64()
    );
    out
}

/// Where landmark `i` stands on the map: a grid 8 m apart.
fn map_position(i: usize) -> [f64; 2] {
    [8.0 * (i % 4) as f64, 8.0 * (i / 4) as f64]
}

/// The robot's pose seeing landmark `i` from `azimuth_deg` at `distance`, facing
/// it (the map→landmark frame: x_L = x, z_L = −y).
fn pose(i: usize, azimuth_deg: f64, distance: f64) -> Pose {
    let [cx, cy] = map_position(i);
    let a = azimuth_deg.to_radians();
    let (x, y) = (cx + distance * a.sin(), cy - distance * a.cos());
    Pose {
        x,
        y,
        z: 0.0,
        yaw_deg: Some((cy - y).atan2(cx - x).to_degrees()),
        quaternion: None,
    }
}

fn request(
    v: &View,
    mode: &str,
    landmark_id: Option<String>,
    yaw: Option<f64>,
    with_pose: bool,
) -> IngestFrameRequest {
    IngestFrameRequest {
        frame: v.frame.clone(),
        provenance: ProvenanceInput {
            robot_id: v.robot.into(),
            sensor_id: format!("{}-stereo", v.robot),
            pose: with_pose.then(|| pose(v.landmark, v.azimuth_deg, v.distance)),
            captured_at: None,
        },
        mode: Some(mode.into()),
        landmark_id,
        label: None,
        view_yaw_deg: yaw,
        observation_id: None,
    }
}

/// A seeded shuffle (xorshift), so every run sends the views in the same order.
fn shuffle<T>(items: &mut [T], mut seed: u64) {
    for i in (1..items.len()).rev() {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        items.swap(i, (seed % (i as u64 + 1)) as usize);
    }
}

fn circular_error(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

fn quantile(mut v: Vec<f64>, p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// `--name value` as a number, if given.
fn number(name: &str) -> Option<f64> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
}

/// The service defaults, or the auto-join rule given on the command line
/// (`--threshold`, `--threshold-near`, `--margin`, `--max-distance`) and the
/// confidence below which an estimated yaw is held out (`--hold`), for
/// calibrating them.
async fn open() -> (tempfile::TempDir, Registry) {
    let dir = tempfile::tempdir().unwrap();
    let mut config = RegistryConfig::default();
    let rule = &mut config.auto_join;
    rule.threshold = number("--threshold").unwrap_or(rule.threshold);
    rule.threshold_near = number("--threshold-near").unwrap_or(rule.threshold_near);
    rule.margin = number("--margin").unwrap_or(rule.margin);
    rule.max_distance_m = number("--max-distance").unwrap_or(rule.max_distance_m);
    config.hold_yaw_below = number("--hold").unwrap_or(config.hold_yaw_below);
    eprintln!(
        "auto join: {:?}, hold below {}",
        config.auto_join, config.hold_yaw_below
    );
    let reg = Registry::open_path(&dir.path().join("fleet.db"), config)
        .await
        .unwrap();
    (dir, reg)
}

async fn map(with_poses: bool) {
    let mut views = views(Some(0.0), Some(22.5));
    shuffle(&mut views, 0x5eed);
    let (_dir, reg) = open().await;
    let started = Instant::now();
    let mut entry_of = Vec::new();
    let mut wrong_joins = 0;
    // each decision, for calibrating the rule: the view's landmark, the best
    // and runner-up entries' (by their first view) and similarities, joined
    let mut log = String::new();
    let first_of = |entry_of: &[String], id: &str| {
        entry_of
            .iter()
            .position(|e| e == id)
            .map(|i| views[i].landmark as i64)
            .unwrap_or(-1)
    };
    for v in &views {
        let r = reg
            .ingest_frame(request(v, "auto", None, None, with_poses))
            .await
            .unwrap();
        if let Some(d) = &r.decision {
            let of = |c: &Option<landmark_registry::registry::AutoCandidate>| {
                c.as_ref().map_or((-1, f64::NAN), |c| {
                    (first_of(&entry_of, &c.landmark_id), c.similarity)
                })
            };
            let ((best, s1), (second, s2)) = (of(&d.best), of(&d.runner_up));
            log.push_str(&format!(
                "{} {best} {s1:.4} {second} {s2:.4} {}\n",
                v.landmark,
                u8::from(d.joined)
            ));
            if d.joined {
                // joined an entry whose first view was another landmark
                wrong_joins += usize::from(best != v.landmark as i64);
            }
        }
        entry_of.push(r.landmark_id.clone());
    }
    if let Some(path) = std::env::args().skip_while(|a| a != "--log").nth(1) {
        std::fs::write(&path, log).unwrap();
    }
    let (mut tp, mut fp, mut fn_) = (0u64, 0u64, 0u64);
    for i in 0..views.len() {
        for j in i + 1..views.len() {
            let same = views[i].landmark == views[j].landmark;
            let together = entry_of[i] == entry_of[j];
            match (same, together) {
                (true, true) => tp += 1,
                (false, true) => fp += 1,
                (true, false) => fn_ += 1,
                _ => {}
            }
        }
    }
    let mut entries = entry_of.clone();
    entries.sort();
    entries.dedup();
    println!(
        "| auto mode{} | {} views, {} landmarks | {} entries | pairwise precision {:.3} | recall {:.3} | {wrong_joins} joins into another landmark's entry | {:.0} s |",
        if with_poses { ", with map poses" } else { ", nothing else known" },
        views.len(),
        catalog().len(),
        entries.len(),
        tp as f64 / (tp + fp).max(1) as f64,
        tp as f64 / (tp + fn_).max(1) as f64,
        started.elapsed().as_secs_f64()
    );
}

/// Top-1 hits and the yaw errors of the correct ones, for `queries` against `ids`.
async fn recognition(reg: &Registry, queries: &[View], ids: &[String]) -> (usize, Vec<f64>) {
    let (mut hits, mut errors) = (0, Vec::new());
    for q in queries {
        let found = reg
            .query(QueryRequest {
                estimate_yaw: Some(true),
                ..QueryRequest::top(Probe::Frame(Box::new(q.frame.clone())), 1)
            })
            .await
            .unwrap();
        if let Some(m) = found.matches.first() {
            if m.landmark_id == ids[q.landmark] {
                hits += 1;
                if let Some(yaw) = m.yaw_deg {
                    errors.push(circular_error(yaw, q.azimuth_deg));
                }
            }
        }
    }
    (hits, errors)
}

async fn yaw() {
    let enrol = views(Some(0.0), None);
    let second = views(None, Some(22.5));
    // recognition: robot A's in-between views, and robot B's (its camera and
    // light) from the enrolled azimuths
    let queries_a = views(Some(22.5), None);
    let queries_b = views(None, Some(0.0));
    let (_dir, reg) = open().await;
    let mut ids = vec![String::new(); catalog().len()];
    for v in &enrol {
        let id = (!ids[v.landmark].is_empty()).then(|| ids[v.landmark].clone());
        let mode = if id.is_some() { "fuse" } else { "create" };
        let r = reg
            .ingest_frame(request(v, mode, id, Some(v.azimuth_deg), false))
            .await
            .unwrap();
        ids[v.landmark] = r.landmark_id;
    }
    let report = |name: &str, queries: &[View], (hits, errors): (usize, Vec<f64>)| {
        println!(
            "| {name} | top-1 {hits}/{} | yaw median {:.1}° | p90 {:.1}° |",
            queries.len(),
            quantile(errors.clone(), 0.5),
            quantile(errors, 0.9)
        );
    };
    for (name, queries) in [
        ("robot A between", &queries_a),
        ("robot B at 0°, 45°, …", &queries_b),
    ] {
        let found = recognition(&reg, queries, &ids).await;
        report(&format!("{name}, before"), queries, found);
    }
    let started = Instant::now();
    let (mut stored, mut held) = (Vec::new(), 0);
    for v in &second {
        let r = reg
            .ingest_frame(request(
                v,
                "fuse",
                Some(ids[v.landmark].clone()),
                None,
                false,
            ))
            .await
            .unwrap();
        if r.in_entry {
            stored.push(circular_error(r.view_yaw_deg, v.azimuth_deg));
        } else {
            held += 1;
        }
    }
    println!(
        "| unknown-yaw fusion of {} views | {} in the entries, {held} held out | stored yaw median {:.1}° | p90 {:.1}° | {:.0} s |",
        second.len(),
        stored.len(),
        quantile(stored.clone(), 0.5),
        quantile(stored, 0.9),
        started.elapsed().as_secs_f64()
    );
    for (name, queries) in [
        ("robot A between", &queries_a),
        ("robot B at 0°, 45°, …", &queries_b),
    ] {
        let found = recognition(&reg, queries, &ids).await;
        report(&format!("{name}, after"), queries, found);
    }
}

fn main() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "yaw") {
        rt.block_on(yaw());
    } else {
        rt.block_on(map(args.iter().any(|a| a == "--poses")));
    }
}
