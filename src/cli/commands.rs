//! Client subcommands: each talks to a running server over gRPC and prints a
//! readable table (or JSON / SVG to a file). Frame directories are read by
//! [`super::frames`], keys managed by [`super::keys`].

use std::path::{Path, PathBuf};

use super::frames::{
    derive_frame_observation_id, derive_observation_id, ingest_request, read_file, read_frame_dir,
    read_spatiogram,
};
use super::progress::Progress;
use super::table::Table;
use super::{rpc, ClientArgs, Error};
use crate::wire::pb;

#[derive(clap::Args, Debug)]
pub struct IngestArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// Frame directories, folders of frame directories, or spatiogram JSON files.
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// For spatiogram files: fuse into this landmark (default: create a new one).
    #[arg(long)]
    pub landmark: Option<String>,
    /// For spatiogram files: the new landmark's label.
    #[arg(long)]
    pub label: Option<String>,
    /// For spatiogram files: the robot of the provenance (a robot key's own when
    /// left out).
    #[arg(long, default_value = "")]
    pub robot: String,
    /// For spatiogram files: the sensor of the provenance.
    #[arg(long, default_value = "")]
    pub sensor: String,
    /// For spatiogram files: the view's yaw (absent: estimated on fuse).
    #[arg(long)]
    pub view_yaw: Option<f64>,
    /// Send again what was sent before. Without it, every frame or file whose
    /// meta names no observation_id gets one from a hash of its content, so
    /// running the same ingest twice adds nothing the second time.
    #[arg(long)]
    pub force: bool,
}

/// What a response warned of, one line each, after its table: `warning: <input>:
/// <field>: <message>` (the input left out for a single query).
fn print_warnings(input: Option<&str>, warnings: &[pb::Warning]) {
    for w in warnings {
        match input {
            Some(input) => eprintln!("warning: {input}: {}: {}", w.field, w.message),
            None => eprintln!("warning: {}: {}", w.field, w.message),
        }
    }
}

/// Whether an aspect went into the fused entry, with its yaw's confidence when
/// it was estimated.
fn entry_cell(held_out: bool, confidence: Option<f64>) -> String {
    let state = if held_out { "held out" } else { "in" };
    match confidence {
        Some(c) => format!("{state} ({c:.3})"),
        None => state.into(),
    }
}

/// `mode: auto` in a few characters: joined or new, best vs runner-up.
fn decision_cell(d: &pb::AutoDecision) -> String {
    let best = d
        .best
        .as_ref()
        .map(|b| format!("{:.3}", b.similarity))
        .unwrap_or_else(|| "-".into());
    let runner_up = d
        .runner_up
        .as_ref()
        .map(|r| format!(" vs {:.3}", r.similarity))
        .unwrap_or_default();
    let verdict = if d.joined { "joined" } else { "new" };
    format!("{verdict}: {best}{runner_up} (≥ {:.2})", d.threshold)
}

/// Expand folders of frame directories; keep spatiogram files and frame dirs.
fn ingest_items(paths: &[PathBuf]) -> Result<Vec<PathBuf>, Error> {
    let mut items = Vec::new();
    for p in paths {
        if p.is_dir() && !p.join("meta.json").exists() {
            let mut children: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|c| c.join("meta.json").exists())
                .collect();
            children.sort();
            if children.is_empty() {
                return Err(format!(
                    "{}: no frame directories (with meta.json) in it",
                    p.display()
                )
                .into());
            }
            items.extend(children);
        } else {
            items.push(p.clone());
        }
    }
    Ok(items)
}

pub async fn ingest(a: IngestArgs) -> Result<(), Error> {
    let items = ingest_items(&a.paths)?;
    let mut c = a.client.connect().await?;
    let mut table = Table::new([
        "input", "landmark", "aspect", "new", "yaw°", "source", "points", "entry", "auto",
    ]);
    let mut failures = 0usize;
    let mut warned = Vec::new();
    let mut decided = Vec::new();
    let mut replays = 0usize;
    // "yes" / "no", or "already" for a retry's answer (nothing added now)
    let mut new_cell = |created: bool, replayed: bool| -> String {
        replays += usize::from(replayed);
        match (replayed, created) {
            (true, _) => "already".into(),
            (false, true) => "yes".into(),
            (false, false) => "no".into(),
        }
    };
    let mut progress = Progress::new(items.len());
    for item in &items {
        let name = item
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let outcome: Result<Vec<String>, Error> = async {
            if item.is_dir() {
                let (frame, meta) = read_frame_dir(item)?;
                let mut request = ingest_request(frame, meta);
                derive_frame_observation_id(&mut request, a.force);
                let r = rpc(c.registry.ingest_frame(request).await)?;
                if !r.warnings.is_empty() {
                    warned.push((name.clone(), r.warnings.clone()));
                }
                if let Some(d) = &r.decision {
                    decided.push((name.clone(), d.reason.clone()));
                }
                Ok(vec![
                    r.landmark_id,
                    r.aspect_id,
                    new_cell(r.created, r.replayed),
                    format!("{:.1}", r.view_yaw_deg),
                    r.yaw_source,
                    r.points.to_string(),
                    entry_cell(r.held_out, r.yaw_confidence),
                    r.decision.as_ref().map(decision_cell).unwrap_or_default(),
                ])
            } else {
                let spatiogram = Some(read_spatiogram(item)?);
                let points = spatiogram.as_ref().map(|s| s.points).unwrap_or(0);
                match &a.landmark {
                    Some(id) => {
                        let mut request = pb::AddAspectRequest {
                            landmark_id: id.clone(),
                            spatiogram,
                            provenance: Some(pb::Provenance {
                                robot_id: a.robot.clone(),
                                sensor_id: a.sensor.clone(),
                                ..Default::default()
                            }),
                            view_yaw_deg: a.view_yaw,
                            ..Default::default()
                        };
                        derive_observation_id(&mut request, |r| &mut r.observation_id, a.force);
                        let r = rpc(c.registry.add_aspect(request).await)?;
                        Ok(vec![
                            r.landmark_id,
                            r.aspect_id,
                            new_cell(false, r.replayed),
                            format!("{:.1}", r.view_yaw_deg),
                            r.yaw_source,
                            points.to_string(),
                            entry_cell(r.held_out, r.yaw_confidence),
                            String::new(),
                        ])
                    }
                    None => {
                        let mut request = pb::CreateLandmarkRequest {
                            label: a.label.clone().unwrap_or_default(),
                            spatiogram,
                            provenance: Some(pb::Provenance {
                                robot_id: a.robot.clone(),
                                sensor_id: a.sensor.clone(),
                                ..Default::default()
                            }),
                            view_yaw_deg: a.view_yaw,
                            ..Default::default()
                        };
                        derive_observation_id(&mut request, |r| &mut r.observation_id, a.force);
                        let r = rpc(c.registry.create_landmark(request).await)?;
                        Ok(vec![
                            r.landmark_id,
                            r.aspect_id,
                            new_cell(true, r.replayed),
                            format!("{:.1}", a.view_yaw.unwrap_or(0.0)),
                            "given".into(),
                            points.to_string(),
                            entry_cell(false, None),
                            String::new(),
                        ])
                    }
                }
            }
        }
        .await;
        match outcome {
            Ok(cells) => table.row(std::iter::once(name.clone()).chain(cells)),
            Err(e) => {
                failures += 1;
                table.row([name.clone(), format!("error: {e}")]);
            }
        }
        progress.step(&name);
    }
    print!("{}", table.render());
    if replays > 0 {
        println!(
            "{replays} of {} already ingested (their observation ids were seen before): nothing added for them",
            items.len()
        );
    }
    for (input, reason) in &decided {
        println!("auto: {input}: {reason}");
    }
    for (input, warnings) in &warned {
        print_warnings(Some(input), warnings);
    }
    if failures > 0 {
        return Err(format!("{failures} of {} inputs failed", items.len()).into());
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct QueryArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// A spatiogram JSON file or a frame directory.
    pub probe: PathBuf,
    /// How many matches, best first [default: the server's limits.default_k, 10
    /// unless configured].
    #[arg(long, short, visible_alias = "top")]
    pub k: Option<u32>,
    /// Skip the yaw search (faster; yaw columns stay empty).
    #[arg(long)]
    pub no_yaw: bool,
    /// `colour_weighted` (ρ̂ · √B), `normalized` (ρ̂) or `raw` (ρ) [default: the
    /// server's, colour_weighted unless configured].
    #[arg(long)]
    pub measure: Option<String>,
    /// Only landmarks with an aspect of this robot.
    #[arg(long)]
    pub robot: Option<String>,
    /// Only landmarks with exactly this label.
    #[arg(long)]
    pub label: Option<String>,
    /// Search the query's origin with the yaw (for views whose origin is off the
    /// landmark's axis); default: the server's setting.
    #[arg(long)]
    pub origin_search: bool,
    /// Show only matches at or above this similarity (0–1); faster.
    #[arg(long)]
    pub min_similarity: Option<f64>,
    /// Return exactly what scoring every stored landmark would (slower); without
    /// it the server says whether its screened result is proven exact.
    #[arg(long)]
    pub exact: bool,
}

fn probe_of(path: &Path) -> Result<pb::query_request::Probe, Error> {
    use pb::query_request::Probe;
    Ok(if path.is_dir() {
        Probe::Frame(read_frame_dir(path)?.0)
    } else {
        Probe::Spatiogram(read_spatiogram(path)?)
    })
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

pub fn matches_table(matches: &[pb::Match]) -> Table {
    let mut t = Table::new([
        "rank",
        "landmark",
        "label",
        "similarity",
        "yaw°",
        "confidence",
        "runner-up°",
    ]);
    for (i, m) in matches.iter().enumerate() {
        t.row([
            (i + 1).to_string(),
            m.landmark_id.clone(),
            m.label.clone(),
            format!("{:.4}", m.similarity),
            opt(m.yaw_deg, 1),
            opt(m.yaw_confidence, 3),
            opt(m.runner_up_yaw_deg, 1),
        ]);
    }
    t
}

pub async fn query(a: QueryArgs) -> Result<(), Error> {
    let probe = probe_of(&a.probe)?;
    let mut c = a.client.connect().await?;
    let r = rpc(c
        .registry
        .query(pb::QueryRequest {
            probe: Some(probe),
            // 0: the server's default_k
            k: a.k.unwrap_or(0),
            estimate_yaw: Some(!a.no_yaw),
            measure: a.measure.unwrap_or_default(),
            filter: Some(pb::QueryFilter {
                robot_id: a.robot.unwrap_or_default(),
                label: a.label.unwrap_or_default(),
                ..Default::default()
            }),
            origin_search: a.origin_search.then_some(true),
            min_similarity: a.min_similarity,
            exact: a.exact.then_some(true),
        })
        .await)?;
    let t = matches_table(&r.matches);
    if t.is_empty() {
        println!("no landmarks match");
    } else {
        print!("{}", t.render());
        let proof = if r.exact {
            "exact (proven equal to exhaustive search)"
        } else {
            "screened (not proven exact; --exact to be sure)"
        };
        println!("measure: {}, {proof}", r.measure);
    }
    print_warnings(None, &r.warnings);
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct ListArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// At most this many (0 = all).
    #[arg(long, default_value_t = 0)]
    pub limit: usize,
    /// Only landmarks with an aspect of this robot.
    #[arg(long)]
    pub robot: Option<String>,
    /// Only landmarks with an aspect of this sensor.
    #[arg(long)]
    pub sensor: Option<String>,
    /// Only labels containing this (case-insensitive).
    #[arg(long)]
    pub label: Option<String>,
    /// Sort by updated_at, created_at (default), label or aspects.
    #[arg(long)]
    pub sort: Option<String>,
    /// Largest first.
    #[arg(long)]
    pub desc: bool,
}

pub async fn list(a: ListArgs) -> Result<(), Error> {
    let mut c = a.client.connect().await?;
    let mut t = Table::new(["landmark", "label", "aspects", "robots", "updated"]);
    let mut cursor = String::new();
    let mut shown = 0usize;
    loop {
        let page = rpc(c
            .registry
            .list_landmarks(pb::ListLandmarksRequest {
                limit: 500,
                cursor: cursor.clone(),
                robot_id: a.robot.clone().unwrap_or_default(),
                sensor_id: a.sensor.clone().unwrap_or_default(),
                label: a.label.clone().unwrap_or_default(),
                sort: a.sort.clone().unwrap_or_default(),
                order: if a.desc { "desc" } else { "" }.into(),
                ..Default::default()
            })
            .await)?;
        for l in page.landmarks {
            if a.limit > 0 && shown == a.limit {
                break;
            }
            t.row([
                l.landmark_id,
                l.label,
                l.aspects.to_string(),
                l.robots.join(","),
                l.updated_at,
            ]);
            shown += 1;
        }
        if page.next_cursor.is_empty() || (a.limit > 0 && shown == a.limit) {
            break;
        }
        cursor = page.next_cursor;
    }
    print!("{}", t.render());
    println!("{shown} landmarks");
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct ShowArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// The landmark's id (as `list` shows it).
    pub landmark_id: String,
}

pub async fn show(a: ShowArgs) -> Result<(), Error> {
    let mut c = a.client.connect().await?;
    let l = rpc(c
        .registry
        .get_landmark(pb::GetLandmarkRequest {
            landmark_id: a.landmark_id.clone(),
        })
        .await)?;
    println!(
        "landmark {}  label {:?}  aspects {}  updated {}",
        l.landmark_id, l.label, l.aspects, l.updated_at
    );
    if let Some(s) = &l.spatiogram {
        let components: usize = s
            .channels
            .iter()
            .flat_map(|c| &c.bins)
            .map(|b| b.components.len())
            .sum();
        println!(
            "spatiogram {}  points {}  channels {}  components {components}",
            s.scheme,
            s.points,
            s.channels.len()
        );
    }
    let mut t = Table::new([
        "aspect", "robot", "sensor", "yaw°", "source", "points", "captured",
    ]);
    let mut cursor = String::new();
    loop {
        let page = rpc(c
            .registry
            .list_aspects(pb::ListAspectsRequest {
                landmark_id: a.landmark_id.clone(),
                limit: 500,
                cursor: cursor.clone(),
            })
            .await)?;
        for x in page.aspects {
            t.row([
                x.aspect_id,
                x.robot_id,
                x.sensor_id,
                format!("{:.1}", x.view_yaw_deg),
                x.yaw_source,
                x.points.to_string(),
                x.captured_at,
            ]);
        }
        if page.next_cursor.is_empty() {
            break;
        }
        cursor = page.next_cursor;
    }
    print!("{}", t.render());
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// A landmark id or a spatiogram JSON file: turned by the yaw found.
    pub a: String,
    /// A landmark id or a spatiogram JSON file: compared as it is.
    pub b: String,
    /// Print the similarity-versus-yaw curve.
    #[arg(long)]
    pub curve: bool,
}

fn reference(s: &str) -> Result<pb::SpatiogramRef, Error> {
    use pb::spatiogram_ref::Target;
    let path = Path::new(s);
    Ok(pb::SpatiogramRef {
        target: Some(if path.is_file() {
            Target::Spatiogram(read_spatiogram(path)?)
        } else {
            Target::LandmarkId(s.to_string())
        }),
    })
}

pub async fn compare(a: CompareArgs) -> Result<(), Error> {
    let mut c = a.client.connect().await?;
    let r = rpc(c
        .registry
        .compare(pb::CompareRequest {
            a: Some(reference(&a.a)?),
            b: Some(reference(&a.b)?),
            estimate_yaw: Some(true),
        })
        .await)?;
    println!(
        "similarity {:.4}  normalized {:.4}  colour-weighted {:.4}  yaw {:.1}°",
        r.similarity, r.normalized_similarity, r.colour_weighted_similarity, r.yaw_deg
    );
    if a.curve {
        let mut t = Table::new(["yaw°", r.measure.as_str()]);
        for p in &r.curve {
            t.row([format!("{:.1}", p.yaw_deg), format!("{:.4}", p.similarity)]);
        }
        print!("{}", t.render());
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// Output file (default: standard output).
    #[arg(long, short)]
    pub out: Option<PathBuf>,
}

pub async fn export(a: ExportArgs) -> Result<(), Error> {
    let mut c = a.client.connect().await?;
    let r = rpc(c.admin.export(pb::ExportRequest {}).await)?;
    match &a.out {
        Some(path) => {
            std::fs::write(path, &r.document_json)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            eprintln!("wrote {} ({} bytes)", path.display(), r.document_json.len());
        }
        None => println!("{}", r.document_json),
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// An export document (`export --out FILE`).
    pub file: PathBuf,
}

pub async fn import(a: ImportArgs) -> Result<(), Error> {
    let document_json = String::from_utf8(read_file(&a.file)?)
        .map_err(|_| format!("{}: not UTF-8", a.file.display()))?;
    let mut c = a.client.connect().await?;
    let r = rpc(c.admin.import(pb::ImportRequest { document_json }).await)?;
    println!(
        "imported {} landmarks, skipped {} already present",
        r.imported.len(),
        r.skipped_existing.len()
    );
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// The landmark's id (as `list` shows it).
    pub landmark_id: String,
    /// xy (front), xz (top) or yz (side).
    #[arg(long, default_value = "xy")]
    pub plane: String,
    /// The SVG file to write.
    #[arg(long, short)]
    pub out: PathBuf,
}

/// A landmark's fused spatiogram as SVG (the same drawing as the REST endpoint).
pub fn landmark_svg(l: &pb::Landmark, plane: crate::svg::Plane) -> Result<String, Error> {
    let s = l
        .spatiogram
        .as_ref()
        .ok_or("the server sent no spatiogram")?;
    let spatiogram = crate::wire::spatiogram_from_pb("spatiogram", s)?;
    let title = if l.label.is_empty() {
        &l.landmark_id
    } else {
        &l.label
    };
    Ok(crate::svg::spatiogram_picture(title, &spatiogram, plane))
}

pub async fn render(a: RenderArgs) -> Result<(), Error> {
    let plane = crate::svg::Plane::parse(&a.plane).ok_or("--plane: xy, xz or yz")?;
    let mut c = a.client.connect().await?;
    let l = rpc(c
        .registry
        .get_landmark(pb::GetLandmarkRequest {
            landmark_id: a.landmark_id,
        })
        .await)?;
    std::fs::write(&a.out, landmark_svg(&l, plane)?)
        .map_err(|e| format!("{}: {e}", a.out.display()))?;
    println!("wrote {}", a.out.display());
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct BackupArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    /// File name inside the server's backup directory.
    pub name: String,
}

pub async fn backup(a: BackupArgs) -> Result<(), Error> {
    let mut c = a.client.connect().await?;
    let r = rpc(c.admin.backup(pb::BackupRequest { name: a.name }).await)?;
    println!("backup written on the server: {}", r.path);
    Ok(())
}
