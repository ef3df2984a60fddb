//! `landmark-registry demo`: a fleet session end to end on a fresh machine.
//!
//! An embedded server starts on a temporary database with API keys (so the demo
//! also shows the roles at work). Robot A (500 px camera, meadow light) enrols
//! each landmark from four views (0/90/180/270°) with known yaw, sending frames
//! with disparity; robot B (700 px camera, farther, darker and warmer, quarry
//! light) sends raw stereo pairs from the 45° views in between and asks which
//! landmark it sees and from where. Everything goes over gRPC like a real robot.
//! Frames (in the CLI's frame-directory format), SVGs and a summary stay in the
//! output directory.

use std::path::{Path, PathBuf};
use std::time::Instant;

use synth::encode::{png_disparity, png_rgb};
use synth::{landmark, render_stereo, CameraPreset, RenderOptions, Scene, Site, StereoFrame};

use super::commands::{landmark_svg, matches_table};
use super::frames::read_frame_dir;
use super::keys::create_key_on;
use super::progress::Progress;
use super::table::Table;
use super::{status_line, ClientArgs, Clients, Error};
use crate::api::server::{Server, ServerConfig};
use crate::auth::Role;
use crate::wire::meta::{CameraJson, FrameMeta, ParamsJson, ProvenanceJson, WindowJson};
use crate::wire::pb;

/// Catalogue landmarks the demo uses, lookalike pairs included.
pub const DEMO_LANDMARKS: [&str; 6] = [
    "kiosk",
    "bench",
    "signpost",
    "beacon_tower",
    "beacon_tower_blue",
    "cairn",
];
const ENROL_AZIMUTHS: [f64; 4] = [0.0, 90.0, 180.0, 270.0];
const QUERY_AZIMUTHS: [f64; 4] = [45.0, 135.0, 225.0, 315.0];

#[derive(clap::Args, Debug, Clone)]
pub struct DemoArgs {
    /// Where frames, SVGs and the summary go.
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// How many of the demo landmarks to use (2 to 6).
    #[arg(long, default_value_t = 6)]
    pub landmarks: usize,
    /// Pipeline: `tuned` (window-quantile slab, origin on the estimated axis,
    /// relative luma rgYn8, 5 cm floor; see BENCHMARKS.md) or `paper` (the SPEC
    /// defaults).
    #[arg(long, default_value = "tuned")]
    pub recipe: String,
}

/// The server configuration for a recipe name, through the config keys a lab
/// would set in its file.
/// `tuned` is the lab's config file `docker/landmark-registry.toml` (compiled in;
/// the built-in recognising recipe), so the demo runs what the README tells a lab
/// to run; `paper` is the one key that restores the paper's recipe.
pub fn recipe_config(name: &str) -> Result<crate::config::Config, Error> {
    let text = match name {
        "paper" => Some((
            "--recipe paper".to_string(),
            "[pipeline]\nrecipe = \"paper\"\n".to_string(),
        )),
        "tuned" => Some((
            "docker/landmark-registry.toml".to_string(),
            include_str!("../../docker/landmark-registry.toml").to_string(),
        )),
        other => return Err(format!("--recipe {other}: expected tuned or paper").into()),
    };
    Ok(crate::config::Config::load(&crate::config::Sources {
        text,
        ..Default::default()
    })?)
}

/// One of robot B's queries.
#[derive(Debug, Clone)]
pub struct QueryOutcome {
    pub landmark: String,
    pub azimuth_deg: f64,
    pub top_label: String,
    pub similarity: f64,
    pub yaw_deg: Option<f64>,
    pub yaw_error_deg: Option<f64>,
}

/// What the demo measured (the test and CI check these numbers).
#[derive(Debug, Clone)]
pub struct DemoReport {
    pub labels: Vec<String>,
    /// Row: robot B's views of a landmark (mean over them); column: stored entry.
    pub matrix: Vec<Vec<f64>>,
    pub queries: Vec<QueryOutcome>,
    pub top1_correct: usize,
    pub median_yaw_error_deg: f64,
    pub aspects_stored: u32,
}

/// Signed difference a − b folded into (−180, 180].
fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    if d > 180.0 {
        d - 360.0
    } else {
        d
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn render(
    preset: &CameraPreset,
    site: &Site,
    name: &str,
    azimuth_deg: f64,
) -> Result<StereoFrame, Error> {
    let spec = landmark(name).ok_or_else(|| format!("unknown landmark {name}"))?;
    let scene = Scene::new(site, &spec);
    let view = preset.view_of(azimuth_deg.to_radians(), &spec);
    let options = RenderOptions {
        supersample: false,
        shadows: true,
        sensor: preset.sensor,
    };
    Ok(render_stereo(&scene, &preset.rig, &view, &options)?)
}

/// Write a frame directory (meta.json, left.png, right.png or disparity.png)
/// and return the meta, so the demo's inputs can be replayed with `ingest`.
fn write_frame(
    dir: &Path,
    frame: &StereoFrame,
    robot: &str,
    raw_pair: bool,
    label: &str,
    view_yaw_deg: Option<f64>,
    axis_camera: Option<[f64; 3]>,
) -> Result<FrameMeta, Error> {
    std::fs::create_dir_all(dir)?;
    let window = frame.window.ok_or("the landmark is not in view")?;
    let camera = frame.rig.camera();
    std::fs::write(dir.join("left.png"), png_rgb(&frame.left))?;
    if raw_pair {
        std::fs::write(dir.join("right.png"), png_rgb(&frame.right))?;
    } else {
        std::fs::write(
            dir.join("disparity.png"),
            png_disparity(&frame.disparity, frame.left.width, frame.left.height),
        )?;
    }
    let meta = FrameMeta {
        camera: Some(CameraJson::from(camera)),
        window: WindowJson::from(window),
        pitch_deg: frame.pitch_rad.to_degrees(),
        roll_deg: 0.0,
        provenance: ProvenanceJson {
            robot_id: robot.into(),
            sensor_id: format!("{robot}-stereo"),
            pose: None,
            captured_at: None,
        },
        mode: Some("auto".into()),
        landmark_id: None,
        label: Some(label.into()),
        view_yaw_deg,
        observation_id: None,
        params: axis_camera.map(|a| ParamsJson {
            axis_camera: Some(a),
            ..ParamsJson::default()
        }),
        query: Default::default(),
    };
    std::fs::write(dir.join("meta.json"), serde_json::to_vec_pretty(&meta)?)?;
    Ok(meta)
}

fn client_for(server: &Server, key: &str) -> ClientArgs {
    ClientArgs {
        server: format!("http://{}", server.grpc_addr),
        api_key: Some(key.to_string()),
        timeout_secs: 120,
        ..ClientArgs::default()
    }
}

async fn create_robot_key(admin: &mut Clients, robot: &str) -> Result<String, Error> {
    let r = admin
        .admin
        .create_api_key(pb::CreateApiKeyRequest {
            name: format!("{robot} (demo)"),
            role: "robot".into(),
            robot_id: robot.into(),
            expires_at: String::new(),
        })
        .await
        .map_err(|s| status_line(&s))?;
    Ok(r.into_inner().secret)
}

pub async fn run(args: DemoArgs) -> Result<DemoReport, Error> {
    let n = args.landmarks.clamp(2, DEMO_LANDMARKS.len());
    let names = &DEMO_LANDMARKS[..n];
    let started = Instant::now();
    std::fs::create_dir_all(&args.out)?;
    let temp = std::env::temp_dir().join(format!(
        "landmark-demo-{}-{}",
        std::process::id(),
        crate::domain::now_ms()
    ));
    std::fs::create_dir_all(&temp)?;
    let db = temp.join("demo.db");
    let admin_key = create_key_on(&db, "demo admin", Role::Admin, None).await?;
    let server = Server::start(ServerConfig {
        db: db.clone(),
        http_addr: "127.0.0.1:0".parse()?,
        grpc_addr: "127.0.0.1:0".parse()?,
        ..recipe_config(&args.recipe)?.server_config()?
    })
    .await?;
    println!("pipeline recipe: {}", args.recipe);
    println!(
        "embedded server: grpc {} http {} (temporary database, API keys required)",
        server.grpc_addr, server.http_addr
    );
    let result = session(
        &args.out,
        names,
        &server,
        &admin_key,
        args.recipe == "tuned",
    )
    .await;
    server.shutdown().await?;
    let _ = std::fs::remove_dir_all(&temp);
    let report = result?;
    println!(
        "done in {:.1} s; frames and SVGs in {}",
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(report)
}

async fn session(
    out: &Path,
    names: &[&str],
    server: &Server,
    admin_key: &str,
    tuned: bool,
) -> Result<DemoReport, Error> {
    // The tuned recipe has both halves of a shared origin: the enrolling robot's
    // known axis and the querying robot's origin search.
    let mut admin = client_for(server, admin_key).connect().await?;
    let key_a = create_robot_key(&mut admin, "robot_a").await?;
    let key_b = create_robot_key(&mut admin, "robot_b").await?;
    let mut robot_a = client_for(server, &key_a).connect().await?;
    let mut robot_b = client_for(server, &key_b).connect().await?;
    println!("keys: one admin, one robot key each for robot_a and robot_b");

    // A robot key cannot claim another robot's observations.
    let spoof_dir = out.join("frames/spoof");
    let f = render(&CameraPreset::robot_a(), &Site::meadow(), names[0], 0.0)?;
    write_frame(&spoof_dir, &f, "robot_b", false, names[0], Some(0.0), None)?;
    let (spoof_frame, _) = read_frame_dir(&spoof_dir)?;
    let refused = robot_a
        .registry
        .ingest_frame(pb::IngestFrameRequest {
            frame: Some(spoof_frame),
            provenance: Some(pb::Provenance {
                robot_id: "robot_b".into(),
                ..Default::default()
            }),
            mode: "create".into(),
            ..Default::default()
        })
        .await;
    match refused {
        Err(s) if s.code() == tonic::Code::PermissionDenied => {
            println!(
                "robot_a's key writing as robot_b: refused ({})",
                s.message()
            )
        }
        other => return Err(format!("robot_a wrote as robot_b: {other:?}").into()),
    }
    let _ = std::fs::remove_dir_all(&spoof_dir);

    println!(
        "\nrobot_a enrols {} landmarks from {:?}° (frames with disparity)",
        names.len(),
        ENROL_AZIMUTHS
    );
    let preset_a = CameraPreset::robot_a();
    let meadow = Site::meadow();
    let mut ids = Vec::new();
    let mut progress = Progress::new(names.len() * ENROL_AZIMUTHS.len());
    let mut aspects_stored = 0;
    for name in names {
        let mut landmark_id = String::new();
        for az in ENROL_AZIMUTHS {
            let frame = render(&preset_a, &meadow, name, az)?;
            let dir = out.join(format!("frames/robot_a/{name}_az{:03}", az as u32));
            // Robot A enrols from known stations round the landmark, so it knows
            // where the landmark's axis is relative to its camera.
            let axis = tuned.then(|| {
                frame
                    .camera_pose
                    .inverse()
                    .transform_point(synth::Vec3::ZERO)
                    .to_array()
            });
            write_frame(&dir, &frame, "robot_a", false, name, Some(az), axis)?;
            let (pb_frame, _) = read_frame_dir(&dir)?;
            let first = landmark_id.is_empty();
            let r = robot_a
                .registry
                .ingest_frame(pb::IngestFrameRequest {
                    frame: Some(pb_frame),
                    provenance: Some(pb::Provenance {
                        robot_id: "robot_a".into(),
                        sensor_id: "robot_a-stereo".into(),
                        ..Default::default()
                    }),
                    mode: if first { "create" } else { "fuse" }.into(),
                    landmark_id: landmark_id.clone(),
                    label: name.to_string(),
                    view_yaw_deg: Some(az),
                    observation_id: format!("{name}-{az}"),
                })
                .await
                .map_err(|s| status_line(&s))?
                .into_inner();
            landmark_id = r.landmark_id;
            aspects_stored += 1;
            progress.step(&format!("{name} {az}°"));
        }
        ids.push(landmark_id);
    }

    println!(
        "\nrobot_b (other camera, distance and light) queries from {:?}° with raw stereo pairs",
        QUERY_AZIMUTHS
    );
    let preset_b = CameraPreset::robot_b();
    let quarry = Site::quarry();
    let labels: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    let mut matrix = vec![vec![0.0; names.len()]; names.len()];
    let mut queries = Vec::new();
    let mut table = Table::new([
        "view",
        "top match",
        "similarity",
        "est. yaw°",
        "true yaw°",
        "error°",
    ]);
    let mut progress = Progress::new(names.len() * QUERY_AZIMUTHS.len());
    let mut example = None;
    for (row, name) in names.iter().enumerate() {
        for az in QUERY_AZIMUTHS {
            let frame = render(&preset_b, &quarry, name, az)?;
            let dir = out.join(format!("frames/robot_b/{name}_az{:03}", az as u32));
            write_frame(&dir, &frame, "robot_b", true, name, None, None)?;
            let (pb_frame, _) = read_frame_dir(&dir)?;
            let r = robot_b
                .registry
                .query(pb::QueryRequest {
                    probe: Some(pb::query_request::Probe::Frame(pb_frame)),
                    k: names.len() as u32,
                    estimate_yaw: Some(true),
                    origin_search: Some(tuned),
                    ..Default::default()
                })
                .await
                .map_err(|s| status_line(&s))?
                .into_inner();
            for m in &r.matches {
                if let Some(col) = ids.iter().position(|id| *id == m.landmark_id) {
                    matrix[row][col] += m.similarity / QUERY_AZIMUTHS.len() as f64;
                }
            }
            let top = r.matches.first().ok_or("the query returned no match")?;
            let yaw_error_deg = top.yaw_deg.map(|y| angle_diff(y, az).abs());
            table.row([
                format!("{name} @{az:.0}°"),
                top.label.clone(),
                format!("{:.3}", top.similarity),
                top.yaw_deg
                    .map(|y| format!("{:.1}", y.rem_euclid(360.0)))
                    .unwrap_or("-".into()),
                format!("{az:.0}"),
                yaw_error_deg
                    .map(|e| format!("{e:.1}"))
                    .unwrap_or("-".into()),
            ]);
            if example.is_none() {
                example = Some((format!("{name} @{az:.0}°"), r.matches.clone()));
            }
            queries.push(QueryOutcome {
                landmark: name.to_string(),
                azimuth_deg: az,
                top_label: top.label.clone(),
                similarity: top.similarity,
                yaw_deg: top.yaw_deg,
                yaw_error_deg,
            });
            progress.step(&format!("{name} {az}°"));
        }
    }
    if let Some((view, matches)) = example {
        println!("\nexample: the full top-{} for {view}", matches.len());
        print!("{}", matches_table(&matches).render());
    }
    println!("\neach query's top match, estimated versus true yaw");
    print!("{}", table.render());

    println!("\nsimilarity matrix (rows: robot_b's views, mean of 4; columns: robot_a's entries)");
    let mut header = vec!["view \\ entry".to_string()];
    header.extend(labels.iter().cloned());
    let mut m = Table::new(header);
    for (i, row) in matrix.iter().enumerate() {
        m.row(std::iter::once(labels[i].clone()).chain(row.iter().map(|v| format!("{v:.3}"))));
    }
    print!("{}", m.render());

    let top1_correct = queries.iter().filter(|q| q.top_label == q.landmark).count();
    let errors: Vec<f64> = queries
        .iter()
        .filter(|q| q.top_label == q.landmark)
        .filter_map(|q| q.yaw_error_deg)
        .collect();
    let median_yaw_error_deg = median(errors);
    let diagonal: f64 = (0..names.len()).map(|i| matrix[i][i]).sum::<f64>() / names.len() as f64;
    let off: f64 = (0..names.len())
        .flat_map(|i| {
            (0..names.len())
                .filter(move |&j| j != i)
                .map(move |j| (i, j))
        })
        .map(|(i, j)| matrix[i][j])
        .sum::<f64>()
        / (names.len() * (names.len() - 1)) as f64;
    println!(
        "\ntop-1 correct: {top1_correct}/{} ({:.0} %)\nmedian yaw error (correct matches): {median_yaw_error_deg:.1}°\n\
         mean similarity: same landmark {diagonal:.3}, different landmarks {off:.3}\naspects stored: {aspects_stored}",
        queries.len(),
        100.0 * top1_correct as f64 / queries.len() as f64
    );

    // Pictures: each fused entry from the front and from above, and the matrix.
    let svg_dir = out.join("svg");
    std::fs::create_dir_all(&svg_dir)?;
    for (id, name) in ids.iter().zip(names) {
        let l = robot_b
            .registry
            .get_landmark(pb::GetLandmarkRequest {
                landmark_id: id.clone(),
            })
            .await
            .map_err(|s| status_line(&s))?
            .into_inner();
        for (plane, tag) in [(crate::svg::Plane::Xy, "xy"), (crate::svg::Plane::Xz, "xz")] {
            std::fs::write(
                svg_dir.join(format!("{name}_{tag}.svg")),
                landmark_svg(&l, plane)?,
            )?;
        }
    }
    std::fs::write(
        svg_dir.join("similarity_matrix.svg"),
        crate::svg::similarity_matrix_svg(&crate::svg::MatrixPicture {
            title: "robot_b views vs robot_a entries",
            labels: &labels,
            values: &matrix,
            cell_px: 64,
        }),
    )?;
    println!("SVGs: {}", svg_dir.display());
    Ok(DemoReport {
        labels,
        matrix,
        queries,
        top1_correct,
        median_yaw_error_deg,
        aspects_stored,
    })
}
