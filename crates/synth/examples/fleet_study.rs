//! Fusion over a fleet's life, studied in the pure core (issue 27): the registry's
//! auto mode and unknown-yaw fusion replayed on rendered views, so that rules can be
//! compared quickly before the registry runs them.
//!
//!     cargo run --release -p synth --example fleet_study -- map [--order random|landmark|robot] [--poses]
//!     cargo run --release -p synth --example fleet_study -- yaw
//!
//! Views: every catalogue landmark seen by robot A at the meadow from 8 azimuths
//! (0°, 45°, …) and by robot B at the quarry (another camera, other light) from the
//! 8 in between: 256 views, the pipeline of the service defaults.

use std::time::Instant;

use spatiogram::orientation::circular_distance;
use spatiogram::{
    fold, Entries, OriginSearch, OriginSearchParams, Placed, Prepared, Spatiogram, TopKParams,
    YawSearchParams,
};
use synth::recognition::{BenchmarkConfig, Crew, Dataset, Recipe};
use synth::{catalog, CameraPreset, Site};

struct View {
    landmark: usize,
    azimuth_deg: f64,
    robot: usize,
    spatiogram: Spatiogram,
    /// The view's origin estimate, landmark frame (m): its map position's error.
    origin_xz: [f64; 2],
}

fn views(recipe: &Recipe) -> Result<Vec<View>, Box<dyn std::error::Error>> {
    let config = BenchmarkConfig {
        landmarks: catalog(),
        enrol: Crew {
            preset: CameraPreset::robot_a(),
            site: Site::meadow(),
        },
        enrol_azimuths_deg: (0..8).map(|k| 45.0 * f64::from(k)).collect(),
        second_site: None,
        query: Crew {
            preset: CameraPreset::robot_b(),
            site: Site::quarry(),
        },
        query_azimuths_deg: (0..8).map(|k| 22.5 + 45.0 * f64::from(k)).collect(),
        ..BenchmarkConfig::standard()
    };
    let start = Instant::now();
    let data = Dataset::render(&config)?;
    let built = data.build(recipe)?;
    let mut out = Vec::new();
    for (entry, yaw, s, stats) in &built.aspects {
        out.push(View {
            landmark: data.entries[*entry].landmark,
            azimuth_deg: yaw.to_degrees(),
            robot: 0,
            spatiogram: s.clone(),
            origin_xz: stats.origin_landmark_xz,
        });
    }
    for ((landmark, azimuth), q) in data.query_truth().into_iter().zip(&built.queries) {
        if let Some((s, stats)) = q {
            out.push(View {
                landmark,
                azimuth_deg: azimuth,
                robot: 1,
                spatiogram: s.clone(),
                origin_xz: stats.origin_landmark_xz,
            });
        }
    }
    eprintln!(
        "{} views rendered and built in {:.1} s",
        out.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(out)
}

/// A registry entry as the study keeps it.
struct Entry {
    spatiogram: Spatiogram,
    members: Vec<usize>,
    /// Map position (landmark axis estimate), when views carry poses.
    position: Option<[f64; 2]>,
}

/// What one view's search against every entry found.
struct Found {
    entry: usize,
    similarity: f64,
    yaw: f64,
    offset_view: [f64; 2],
    runner_up: f64,
}

struct Study {
    recipe: Recipe,
    origin: OriginSearchParams,
}

impl Study {
    fn search(&self, view: &Spatiogram, entries: &[Entry]) -> Option<Found> {
        if entries.is_empty() {
            return None;
        }
        let list: Vec<(usize, &Spatiogram)> = entries
            .iter()
            .enumerate()
            .map(|(i, e)| (i, &e.spatiogram))
            .collect();
        let compiled = Entries::new(&list);
        let params = TopKParams {
            k: 2,
            similarity: self.recipe.similarity,
            yaw: Some(self.recipe.yaw),
            min_similarity: None,
        };
        let ranked = compiled
            .rank(view, &params, Some(self.origin))
            .expect("valid search");
        let best = ranked.first()?;
        let keep = self
            .recipe
            .yaw_cue
            .channels(view.scheme())
            .expect("a chroma cue");
        let yaw = spatiogram::yaw_on_channels(
            view,
            best.offset_m,
            compiled.full(best.found.id).expect("stored"),
            &keep,
            self.recipe.yaw,
            self.recipe.similarity,
        )
        .expect("valid");
        Some(Found {
            entry: best.found.id,
            similarity: best.found.similarity,
            yaw: yaw.best.yaw,
            offset_view: best.offset_m,
            runner_up: ranked.get(1).map_or(0.0, |m| m.found.similarity),
        })
    }

    fn fold_into(
        &self,
        entry: Option<&Spatiogram>,
        view: &Spatiogram,
        yaw: f64,
        offset_view: [f64; 2],
    ) -> Spatiogram {
        // the view-frame offset turned into the landmark frame
        let (s, c) = yaw.sin_cos();
        let offset_m = [
            c * offset_view[0] + s * offset_view[1],
            -s * offset_view[0] + c * offset_view[1],
        ];
        fold(
            entry,
            Placed {
                spatiogram: view,
                yaw,
                offset_m,
            },
            &self.recipe.fusion,
        )
        .expect("valid fold")
    }
}

/// Pairwise precision and recall of a grouping against the truth.
fn pairwise(truth: &[usize], group: &[usize]) -> (f64, f64) {
    let (mut both, mut same_group, mut same_truth) = (0u64, 0u64, 0u64);
    for i in 0..truth.len() {
        for j in i + 1..truth.len() {
            let t = truth[i] == truth[j];
            let g = group[i] == group[j];
            both += u64::from(t && g);
            same_group += u64::from(g);
            same_truth += u64::from(t);
        }
    }
    (
        both as f64 / same_group.max(1) as f64,
        both as f64 / same_truth.max(1) as f64,
    )
}

fn shuffled(n: usize, seed: u64) -> Vec<usize> {
    let mut rng = spatiogram::rng::SplitMix64::new(seed);
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.index(i + 1);
        order.swap(i, j);
    }
    order
}

#[derive(Clone, Copy, Debug)]
struct Rule {
    threshold: f64,
    margin: f64,
    gate_m: Option<f64>,
}

fn map_building(
    views: &[View],
    study: &Study,
    order: &[usize],
    rule: Rule,
    positions: Option<&[[f64; 2]]>,
    log: bool,
) -> (f64, f64, usize) {
    let mut entries: Vec<Entry> = Vec::new();
    let mut group = vec![usize::MAX; views.len()];
    for &v in order {
        let view = &views[v];
        let position = positions.map(|p| {
            let at = p[view.landmark];
            [at[0] + view.origin_xz[0], at[1] + view.origin_xz[1]]
        });
        // with positions, only entries within the gate are candidates
        let (candidates, map): (Vec<Entry>, Vec<usize>) = match (position, rule.gate_m) {
            (Some(p), Some(gate)) => entries
                .iter()
                .enumerate()
                .filter(|(_, e)| {
                    e.position
                        .is_none_or(|q| (q[0] - p[0]).hypot(q[1] - p[1]) <= gate)
                })
                .map(|(i, e)| {
                    (
                        Entry {
                            spatiogram: e.spatiogram.clone(),
                            members: Vec::new(),
                            position: e.position,
                        },
                        i,
                    )
                })
                .unzip(),
            _ => (
                entries
                    .iter()
                    .map(|e| Entry {
                        spatiogram: e.spatiogram.clone(),
                        members: Vec::new(),
                        position: e.position,
                    })
                    .collect(),
                (0..entries.len()).collect(),
            ),
        };
        let found = study.search(&view.spatiogram, &candidates);
        let join = found.as_ref().filter(|f| {
            f.similarity >= rule.threshold && f.similarity - f.runner_up >= rule.margin
        });
        if log {
            if let Some(f) = &found {
                let e = &entries[map[f.entry]];
                let truth_here = e
                    .members
                    .iter()
                    .filter(|&&m| views[m].landmark == view.landmark)
                    .count();
                println!(
                    "view {v:3} ({:>24} {:5.1}° r{}) best {:.3} runner-up {:.3} entry {:3} ({}/{} true) → {}",
                    view.landmark,
                    view.azimuth_deg,
                    view.robot,
                    f.similarity,
                    f.runner_up,
                    map[f.entry],
                    truth_here,
                    e.members.len(),
                    if join.is_some() { "join" } else { "create" }
                );
            }
        }
        match join {
            Some(f) => {
                let e = &mut entries[map[f.entry]];
                e.spatiogram =
                    study.fold_into(Some(&e.spatiogram), &view.spatiogram, f.yaw, f.offset_view);
                e.members.push(v);
                group[v] = map[f.entry];
            }
            None => {
                entries.push(Entry {
                    spatiogram: study.fold_into(None, &view.spatiogram, 0.0, [0.0, 0.0]),
                    members: vec![v],
                    position,
                });
                group[v] = entries.len() - 1;
            }
        }
    }
    let truth: Vec<usize> = views.iter().map(|v| v.landmark).collect();
    let (p, r) = pairwise(&truth, &group);
    (p, r, entries.len())
}

/// Top-1 and yaw median of `queries` against `entries` (one per landmark).
fn recognition(
    views: &[View],
    queries: &[usize],
    entries: &[Spatiogram],
    study: &Study,
) -> (usize, f64) {
    let list: Vec<(usize, &Spatiogram)> = entries.iter().enumerate().collect();
    let compiled = Entries::new(&list);
    let params = TopKParams {
        k: 1,
        similarity: study.recipe.similarity,
        yaw: Some(study.recipe.yaw),
        min_similarity: None,
    };
    let keep = study
        .recipe
        .yaw_cue
        .channels(entries[0].scheme())
        .expect("chroma");
    let mut correct = 0;
    let mut errors = Vec::new();
    for &q in queries {
        let v = &views[q];
        let ranked = compiled
            .rank(&v.spatiogram, &params, Some(study.origin))
            .expect("valid");
        let top = &ranked[0];
        if top.found.id != v.landmark {
            eprintln!(
                "  miss: l{} at {}° → l{} ({:.3})",
                v.landmark, v.azimuth_deg, top.found.id, top.found.similarity
            );
        }
        if top.found.id == v.landmark {
            correct += 1;
            let y = spatiogram::yaw_on_channels(
                &v.spatiogram,
                top.offset_m,
                compiled.full(top.found.id).expect("stored"),
                &keep,
                study.recipe.yaw,
                study.recipe.similarity,
            )
            .expect("valid");
            errors.push(circular_distance(y.best.yaw, v.azimuth_deg.to_radians()).to_degrees());
        }
    }
    errors.sort_by(f64::total_cmp);
    (
        correct,
        errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN),
    )
}

/// Entries enrolled from robot A's four views of known yaw; robot B's eight views
/// fused in with their yaw estimated; robot A's four in-between views queried
/// before and after.
fn unknown_yaw(views: &[View], study: &Study, hold_below: f64, batch: bool) {
    let enrol: Vec<usize> = (0..views.len())
        .filter(|&i| views[i].robot == 0 && views[i].azimuth_deg % 90.0 == 0.0)
        .collect();
    let queries: Vec<usize> = (0..views.len())
        .filter(|&i| views[i].robot == 0 && views[i].azimuth_deg % 90.0 != 0.0)
        .collect();
    let fused: Vec<usize> = (0..views.len()).filter(|&i| views[i].robot == 1).collect();
    let mut entries: Vec<Option<Spatiogram>> = vec![None; 16];
    // per landmark: the registered aspects (view, yaw, offset)
    let mut placed: Vec<Vec<(usize, f64, [f64; 2])>> = vec![Vec::new(); 16];
    if batch {
        for l in 0..16 {
            let members: Vec<usize> = enrol
                .iter()
                .copied()
                .filter(|&i| views[i].landmark == l)
                .collect();
            let aspects: Vec<spatiogram::Aspect<'_>> = members
                .iter()
                .map(|&i| spatiogram::Aspect {
                    spatiogram: &views[i].spatiogram,
                    yaw: views[i].azimuth_deg.to_radians(),
                    anchored: false,
                })
                .collect();
            let (entry, offsets) =
                spatiogram::fuse_registered(&aspects, &study.recipe.fusion).expect("fuse");
            entries[l] = Some(entry);
            placed[l] = members
                .iter()
                .zip(&offsets)
                .map(|(&i, o)| (i, views[i].azimuth_deg.to_radians(), *o))
                .collect();
        }
    } else {
        for &i in &enrol {
            let v = &views[i];
            let yaw = v.azimuth_deg.to_radians();
            let offset = match &entries[v.landmark] {
                None => [0.0, 0.0],
                Some(e) => {
                    let search = OriginSearch::new(&v.spatiogram, study.origin, study.recipe.yaw)
                        .expect("valid");
                    search
                        .offset_at_yaw(&Prepared::new(e), yaw, study.recipe.similarity)
                        .0
                }
            };
            entries[v.landmark] =
                Some(study.fold_into(entries[v.landmark].as_ref(), &v.spatiogram, yaw, offset));
        }
    }
    let before: Vec<Spatiogram> = entries
        .iter()
        .map(|e| e.clone().expect("enrolled"))
        .collect();
    let (c0, y0) = recognition(views, &queries, &before, study);
    println!("before: top-1 {c0}/{} yaw median {y0:.1}°", queries.len());
    let keep = study
        .recipe
        .yaw_cue
        .channels(before[0].scheme())
        .expect("chroma");
    let mut stored = Vec::new();
    let mut held = 0;
    for &i in &fused {
        let v = &views[i];
        let entry = entries[v.landmark].clone().expect("enrolled");
        let list = [(0usize, &entry)];
        let compiled = Entries::new(&list);
        let params = TopKParams {
            k: 1,
            similarity: study.recipe.similarity,
            yaw: Some(study.recipe.yaw),
            min_similarity: None,
        };
        let ranked = compiled
            .rank(&v.spatiogram, &params, Some(study.origin))
            .expect("valid");
        let top = &ranked[0];
        let y = spatiogram::yaw_on_channels(
            &v.spatiogram,
            top.offset_m,
            compiled.full(0).expect("stored"),
            &keep,
            study.recipe.yaw,
            study.recipe.similarity,
        )
        .expect("valid");
        let error = circular_distance(y.best.yaw, v.azimuth_deg.to_radians()).to_degrees();
        stored.push((error, y.confidence));
        if y.confidence < hold_below {
            held += 1;
            continue;
        }
        let offset = match std::env::var("OFFSET").as_deref() {
            Ok("zero") => [0.0, 0.0],
            Ok("one") => {
                let new = spatiogram::Aspect {
                    spatiogram: &v.spatiogram,
                    yaw: y.best.yaw,
                    anchored: false,
                };
                let others: Vec<(spatiogram::Aspect<'_>, [f64; 2])> = placed[v.landmark]
                    .iter()
                    .map(|&(i, yaw, o)| {
                        (
                            spatiogram::Aspect {
                                spatiogram: &views[i].spatiogram,
                                yaw,
                                anchored: false,
                            },
                            o,
                        )
                    })
                    .collect();
                let o = spatiogram::register_one(
                    &new,
                    &others,
                    &study.recipe.fusion.registration.expect("registers"),
                )
                .expect("valid")
                .unwrap_or([0.0, 0.0]);
                // landmark frame → the view frame fold_into expects
                let (s, c) = y.best.yaw.sin_cos();
                [c * o[0] - s * o[1], s * o[0] + c * o[1]]
            }
            Ok("at_yaw") => {
                OriginSearch::new(&v.spatiogram, study.origin, study.recipe.yaw)
                    .expect("valid")
                    .offset_at_yaw(
                        compiled.full(0).expect("stored"),
                        y.best.yaw,
                        study.recipe.similarity,
                    )
                    .0
            }
            _ => top.offset_m,
        };
        entries[v.landmark] =
            Some(study.fold_into(Some(&entry), &v.spatiogram, y.best.yaw, offset));
    }
    let mut errors: Vec<f64> = stored.iter().map(|s| s.0).collect();
    errors.sort_by(f64::total_cmp);
    let n = errors.len();
    println!(
        "stored yaw error: median {:.1}° p90 {:.1}° ({n} views, {held} held out)",
        errors[n / 2],
        errors[(9 * n) / 10]
    );
    let mut kept: Vec<f64> = stored
        .iter()
        .filter(|s| s.1 >= hold_below)
        .map(|s| s.0)
        .collect();
    kept.sort_by(f64::total_cmp);
    if !kept.is_empty() {
        println!(
            "  fused ones: median {:.1}° p90 {:.1}° ({})",
            kept[kept.len() / 2],
            kept[(9 * kept.len()) / 10],
            kept.len()
        );
    }
    for (e, c) in &stored {
        print!("{e:.0}/{c:.3} ");
    }
    println!();
    let after: Vec<Spatiogram> = entries
        .iter()
        .map(|e| e.clone().expect("enrolled"))
        .collect();
    let (c1, y1) = recognition(views, &queries, &after, study);
    println!("after: top-1 {c1}/{} yaw median {y1:.1}°", queries.len());
}

/// Entries kept clean by the truth: for every arrival, its similarity to its own
/// landmark's entry and to the best other one, as the entry grows.
fn oracle(views: &[View], study: &Study, order: &[usize]) {
    let mut entries: Vec<Option<Entry>> = (0..16).map(|_| None).collect();
    let mut first_azimuth = [0.0f64; 16];
    for &v in order {
        let view = &views[v];
        let own: Vec<Entry> = entries[view.landmark]
            .iter()
            .map(|e| Entry {
                spatiogram: e.spatiogram.clone(),
                members: Vec::new(),
                position: None,
            })
            .collect();
        let others: Vec<(usize, Entry)> = entries
            .iter()
            .enumerate()
            .filter(|(l, _)| *l != view.landmark)
            .filter_map(|(l, e)| {
                e.as_ref().map(|e| {
                    (
                        l,
                        Entry {
                            spatiogram: e.spatiogram.clone(),
                            members: Vec::new(),
                            position: None,
                        },
                    )
                })
            })
            .collect();
        let own_found = study.search(&view.spatiogram, &own);
        let (other_ids, other_entries): (Vec<usize>, Vec<Entry>) = others.into_iter().unzip();
        let other_found = study.search(&view.spatiogram, &other_entries);
        let n = entries[view.landmark]
            .as_ref()
            .map_or(0, |e| e.members.len());
        println!(
            "view {v:3} l{:2} {:5.1}° r{} own({n:2}) {} best other {}",
            view.landmark,
            view.azimuth_deg,
            view.robot,
            own_found.as_ref().map_or("  -  ".to_string(), |f| format!(
                "{:.3} yaw err {:5.1}",
                f.similarity,
                circular_distance(
                    f.yaw,
                    (view.azimuth_deg - first_azimuth[view.landmark]).to_radians()
                )
                .to_degrees()
            )),
            other_found
                .as_ref()
                .map_or("  -  ".to_string(), |f| format!(
                    "{:.3} (l{})",
                    f.similarity, other_ids[f.entry]
                )),
        );
        let slot = &mut entries[view.landmark];
        match (slot.as_mut(), own_found) {
            (Some(e), Some(f)) => {
                e.spatiogram =
                    study.fold_into(Some(&e.spatiogram), &view.spatiogram, f.yaw, f.offset_view);
                e.members.push(v);
            }
            _ => {
                first_azimuth[view.landmark] = view.azimuth_deg;
                *slot = Some(Entry {
                    spatiogram: study.fold_into(None, &view.spatiogram, 0.0, [0.0, 0.0]),
                    members: vec![v],
                    position: None,
                })
            }
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut recipe = Recipe::service();
    if let Some(i) = args.iter().position(|a| a == "--cap") {
        recipe.fusion.max_components_per_bin = args[i + 1].parse()?;
    }
    let study = Study {
        origin: OriginSearchParams::standard(),
        recipe: recipe.clone(),
    };
    let _ = YawSearchParams::default();
    let _ = (OriginSearch::new, Prepared::new);
    for (i, l) in catalog().iter().enumerate() {
        eprintln!("l{i} = {}", l.name);
    }
    let views = views(&recipe)?;
    match args.first().map(String::as_str) {
        Some("map") | None => {
            let log = args.iter().any(|a| a == "--log");
            let poses = args.iter().any(|a| a == "--poses");
            let positions: Vec<[f64; 2]> = (0..16)
                .map(|i| [8.0 * (i % 4) as f64, 8.0 * (i / 4) as f64])
                .collect();
            let thresholds: Vec<f64> = match args.iter().position(|a| a == "--threshold") {
                Some(i) => vec![args[i + 1].parse()?],
                None => vec![0.4, 0.5, 0.6, 0.7],
            };
            let margins: Vec<f64> = match args.iter().position(|a| a == "--margin") {
                Some(i) => vec![args[i + 1].parse()?],
                None => vec![0.0, 0.05, 0.1],
            };
            for seed in [1u64, 2, 3] {
                let order = shuffled(views.len(), seed);
                for &threshold in &thresholds {
                    for &margin in &margins {
                        let rule = Rule {
                            threshold,
                            margin,
                            gate_m: poses.then_some(3.0),
                        };
                        let start = Instant::now();
                        let (p, r, n) = map_building(
                            &views,
                            &study,
                            &order,
                            rule,
                            poses.then_some(&positions[..]),
                            log,
                        );
                        println!(
                            "seed {seed} threshold {threshold:.2} margin {margin:.2}: precision {p:.3} recall {r:.3}, {n} entries ({:.1} s)",
                            start.elapsed().as_secs_f64()
                        );
                    }
                }
            }
        }
        Some("pairs") => {
            // every view against every other view as a one-view entry
            use rayon::prelude::*;
            let list: Vec<(usize, &Spatiogram)> = views
                .iter()
                .enumerate()
                .map(|(i, v)| (i, &v.spatiogram))
                .collect();
            let compiled = Entries::new(&list);
            let params = TopKParams {
                k: views.len(),
                similarity: study.recipe.similarity,
                yaw: Some(study.recipe.yaw),
                min_similarity: None,
            };
            let rows: Vec<String> = views
                .par_iter()
                .enumerate()
                .map(|(i, v)| {
                    let ranked = compiled
                        .rank(&v.spatiogram, &params, Some(study.origin))
                        .expect("valid");
                    let mut row = vec![0.0; views.len()];
                    for m in ranked {
                        row[m.found.id] = m.found.similarity;
                    }
                    format!(
                        "{i} {} {} {} {}",
                        v.landmark,
                        v.azimuth_deg,
                        v.robot,
                        row.iter()
                            .map(|x| format!("{x:.4}"))
                            .collect::<Vec<_>>()
                            .join(" ")
                    )
                })
                .collect();
            for r in rows {
                println!("{r}");
            }
        }
        Some("yaw") => {
            let hold_below: f64 = match args.iter().position(|a| a == "--hold-below") {
                Some(i) => args[i + 1].parse()?,
                None => -1.0,
            };
            unknown_yaw(
                &views,
                &study,
                hold_below,
                args.iter().any(|a| a == "--batch"),
            );
        }
        Some("oracle") => {
            let order = shuffled(views.len(), 1);
            oracle(&views, &study, &order);
        }
        Some(other) => return Err(format!("unknown study {other}").into()),
    }
    Ok(())
}
