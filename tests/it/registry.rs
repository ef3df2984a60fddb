//! The registry on a temp-file database: round trips, restart, concurrency,
//! idempotency, rejected input, the change feed, rebuild and backup.

use std::sync::Arc;

use landmark_registry::domain::{EventKind, YawSource};
use landmark_registry::registry::{
    AddAspectRequest, CreateLandmarkRequest, IngestResult, ListLandmarksRequest, Probe,
    ProvenanceInput, QueryRequest, Registry, RegistryConfig, RegistryError,
};
use landmark_registry::spatiogram::Spatiogram;
use synth::cloud::{CloudObject, ViewSampling, DEBRIS_PALETTE};

pub fn view(object: u64, azimuth_deg: f64, seed: u64) -> Spatiogram {
    CloudObject::random(object, &DEBRIS_PALETTE)
        .view(
            azimuth_deg.to_radians(),
            &ViewSampling {
                samples: 3000,
                seed,
                ..ViewSampling::default()
            },
        )
        .spatiogram(&Default::default())
        .unwrap()
}

pub fn provenance(robot: &str) -> ProvenanceInput {
    ProvenanceInput {
        robot_id: robot.into(),
        sensor_id: format!("{robot}-stereo"),
        pose: None,
        captured_at: Some("2026-12-13T10:00:00Z".into()),
    }
}

/// The registry database of a test's temp dir (PostgreSQL under the switch).
pub fn db_path(dir: &tempfile::TempDir) -> std::path::PathBuf {
    crate::support::test_db(dir.path(), "landmarks.db")
}

pub async fn open(dir: &tempfile::TempDir) -> Registry {
    Registry::open_path(&db_path(dir), RegistryConfig::default())
        .await
        .unwrap()
}

fn create(label: &str, s: Spatiogram, yaw: Option<f64>) -> CreateLandmarkRequest {
    CreateLandmarkRequest {
        label: Some(label.into()),
        spatiogram: s,
        provenance: provenance("r1"),
        view_yaw_deg: yaw,
        observation_id: None,
    }
}

/// `n` landmarks, one view each of random objects 0..n; their ids.
async fn create_piles(reg: &Registry, n: u64) -> Vec<String> {
    let mut ids = Vec::new();
    for object in 0..n {
        let made = reg
            .create_landmark(create(
                &format!("pile-{object}"),
                view(object, 0.0, 1),
                None,
            ))
            .await
            .unwrap();
        ids.push(made.landmark_id);
    }
    ids
}

fn add(id: &str, s: Spatiogram, yaw: Option<f64>, robot: &str) -> AddAspectRequest {
    AddAspectRequest {
        landmark_id: id.into(),
        spatiogram: s,
        provenance: provenance(robot),
        view_yaw_deg: yaw,
        observation_id: None,
    }
}

fn query(s: Spatiogram, k: u32) -> QueryRequest {
    QueryRequest::top(Probe::Spatiogram(s), k)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ingest_fuse_query_delete_and_restart() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let mut ids = Vec::new();
    for object in 0..6u64 {
        let made = reg
            .create_landmark(create(
                &format!("pile-{object}"),
                view(object, 0.0, 1),
                None,
            ))
            .await
            .unwrap();
        assert!(made.created);
        for (k, az) in [90.0, 180.0, 270.0].into_iter().enumerate() {
            let fused = reg
                .add_aspect(add(
                    &made.landmark_id,
                    view(object, az, 2 + k as u64),
                    Some(az),
                    "r2",
                ))
                .await
                .unwrap();
            assert_eq!(fused.yaw_source, YawSource::Given);
            assert!(!fused.created);
        }
        ids.push(made.landmark_id);
    }
    // A view of object 3 from an unseen azimuth finds it, with its yaw.
    let found = reg.query(query(view(3, 135.0, 99), 3)).await.unwrap();
    assert_eq!(found.matches[0].landmark_id, ids[3]);
    assert_eq!(found.matches.len(), 3);
    let yaw = found.matches[0].yaw_deg.unwrap();
    assert!((yaw - 135.0).abs() < 15.0, "yaw {yaw}");

    let detail = reg.get_landmark(&ids[3]).await.unwrap();
    assert_eq!(detail.summary.aspects, 4);
    assert_eq!(detail.version, 4);
    let first = ListLandmarksRequest {
        limit: Some(4),
        ..Default::default()
    };
    let page = reg.list_landmarks(first.clone()).await.unwrap();
    assert_eq!(page.items.len(), 4);
    let rest = reg
        .list_landmarks(ListLandmarksRequest {
            cursor: page.next_cursor.clone(),
            ..first
        })
        .await
        .unwrap();
    assert_eq!(rest.items.len(), 2);
    assert!(rest.next_cursor.is_none());
    let all: Vec<String> = page
        .items
        .iter()
        .chain(&rest.items)
        .map(|l| l.landmark_id.clone())
        .collect();
    assert_eq!(all, ids, "pages are in creation order and complete");
    let aspects = reg.list_aspects(&ids[3], Some(3), None).await.unwrap();
    assert_eq!(aspects.items.len(), 3);
    assert_eq!(
        reg.list_aspects(&ids[3], Some(3), aspects.next_cursor)
            .await
            .unwrap()
            .items
            .len(),
        1
    );

    reg.delete_landmark(&ids[5]).await.unwrap();
    assert!(matches!(
        reg.get_landmark(&ids[5]).await,
        Err(RegistryError::NotFound { .. })
    ));
    assert!(matches!(
        reg.delete_landmark(&ids[5]).await,
        Err(RegistryError::NotFound { .. })
    ));
    let counts = reg.counts().await.unwrap();
    assert_eq!((counts.landmarks, counts.aspects), (5, 20));

    // Restart on the same file: the same answers.
    let before = reg.query(query(view(1, 200.0, 7), 5)).await.unwrap();
    reg.shutdown().await.unwrap();
    drop(reg);
    let reg = open(&dir).await;
    let after = reg.query(query(view(1, 200.0, 7), 5)).await.unwrap();
    assert_eq!(before, after);
    assert_eq!(reg.get_landmark(&ids[3]).await.unwrap(), detail);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sixteen_concurrent_fusions_lose_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let reg = Arc::new(open(&dir).await);
    let made = reg
        .create_landmark(create("busy", view(42, 0.0, 1), None))
        .await
        .unwrap();
    let mut tasks = Vec::new();
    for t in 0..16u64 {
        let reg = reg.clone();
        let id = made.landmark_id.clone();
        tasks.push(tokio::spawn(async move {
            let az = (t * 23) as f64;
            reg.add_aspect(add(
                &id,
                view(42, az, 100 + t),
                Some(az),
                &format!("robot-{t}"),
            ))
            .await
            .unwrap()
        }));
    }
    for t in tasks {
        t.await.unwrap();
    }
    let detail = reg.get_landmark(&made.landmark_id).await.unwrap();
    assert_eq!(detail.summary.aspects, 17);
    assert_eq!(detail.version, 17);
    let stored = reg.store().aspects_of(&made.landmark_id).await.unwrap();
    assert_eq!(stored.len(), 17);
    // the entry is the fold of all its stored aspects in the order they came
    let rebuilt = reg.rebuild(&made.landmark_id).await.unwrap();
    assert_eq!(
        detail.spatiogram, rebuilt.spatiogram,
        "the entry is what a rebuild from its stored aspects gives"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn retries_are_idempotent_and_reuse_is_a_conflict() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let mut req = create("door", view(7, 0.0, 1), None);
    req.observation_id = Some("obs-1".into());
    let first = reg.create_landmark(req.clone()).await.unwrap();
    let again = reg.create_landmark(req.clone()).await.unwrap();
    // the first answer again, saying it is a replay
    assert!(!first.replayed && again.replayed);
    assert_eq!(
        IngestResult {
            replayed: false,
            ..again
        },
        first
    );
    let mut add_req = add(&first.landmark_id, view(7, 90.0, 2), None, "r1");
    add_req.observation_id = Some("obs-2".into());
    let fused = reg.add_aspect(add_req.clone()).await.unwrap();
    assert_eq!(fused.yaw_source, YawSource::Estimated);
    let replayed = reg.add_aspect(add_req.clone()).await.unwrap();
    assert!(replayed.replayed);
    assert_eq!(
        IngestResult {
            replayed: false,
            ..replayed
        },
        fused
    );
    let counts = reg.counts().await.unwrap();
    assert_eq!(
        (counts.landmarks, counts.aspects, counts.observations),
        (1, 2, 2)
    );

    // the same id with another payload
    let mut other = req.clone();
    other.spatiogram = view(8, 0.0, 1);
    let err = reg.create_landmark(other).await.unwrap_err();
    assert!(
        matches!(err, RegistryError::Conflict { ref field, .. } if field == "observation_id"),
        "{err}"
    );
    // ids are per robot: another robot may use the same observation id
    let mut other_robot = req.clone();
    other_robot.provenance = provenance("r9");
    assert!(reg.create_landmark(other_robot).await.unwrap().created);
    assert_eq!(reg.counts().await.unwrap().aspects, 3);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rejected_inputs_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let made = reg
        .create_landmark(create("keep", view(1, 0.0, 1), None))
        .await
        .unwrap();
    let before = reg.counts().await.unwrap();

    let mut bad_robot = add(&made.landmark_id, view(1, 90.0, 2), None, "r1");
    bad_robot.provenance.robot_id = String::new();
    let mut bad_time = add(&made.landmark_id, view(1, 90.0, 2), None, "r1");
    bad_time.provenance.captured_at = Some("tomorrow".into());
    let mut bad_yaw = add(&made.landmark_id, view(1, 90.0, 2), None, "r1");
    bad_yaw.view_yaw_deg = Some(f64::NAN);
    let unknown = add(
        "00000000-0000-7000-8000-000000000000",
        view(1, 90.0, 2),
        None,
        "r1",
    );
    let mut other_scheme = add(&made.landmark_id, view(1, 90.0, 2), None, "r1");
    other_scheme.spatiogram = {
        let params = landmark_registry::spatiogram::BuildParams {
            scheme: landmark_registry::spatiogram::Scheme::rgy(16).unwrap(),
            ..Default::default()
        };
        CloudObject::random(1, &DEBRIS_PALETTE)
            .view(0.0, &ViewSampling::default())
            .spatiogram(&params)
            .unwrap()
    };
    let cases = [
        (bad_robot, "robot_id"),
        (bad_time, "captured_at"),
        (bad_yaw, "view_yaw_deg"),
        (other_scheme, "scheme"),
    ];
    for (req, field) in cases {
        let err = reg.add_aspect(req).await.unwrap_err();
        assert_eq!(err.field(), Some(field), "{err}");
    }
    assert!(matches!(
        reg.add_aspect(unknown).await,
        Err(RegistryError::NotFound { .. })
    ));
    let mut bad_label = create("x", view(2, 0.0, 1), None);
    bad_label.label = Some("a\nb".into());
    assert_eq!(
        reg.create_landmark(bad_label).await.unwrap_err().field(),
        Some("label")
    );
    assert_eq!(
        reg.query(query(view(1, 0.0, 1), 0))
            .await
            .unwrap_err()
            .field(),
        Some("k")
    );
    assert_eq!(reg.counts().await.unwrap(), before);
    assert_eq!(
        reg.get_landmark(&made.landmark_id).await.unwrap().version,
        1
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn watchers_see_created_fused_deleted_and_rebuild_and_backup_work() {
    let dir = tempfile::tempdir().unwrap();
    let reg = open(&dir).await;
    let mut feed = reg.subscribe();
    let made = reg
        .create_landmark(create("tower", view(3, 0.0, 1), None))
        .await
        .unwrap();
    reg.add_aspect(add(&made.landmark_id, view(3, 90.0, 2), Some(90.0), "r1"))
        .await
        .unwrap();
    let rebuilt = reg.rebuild(&made.landmark_id).await.unwrap();
    assert_eq!(rebuilt.version, 3);
    let backup = dir.path().join("backup.db");
    let backed_up = reg.backup(&backup).await;
    if crate::support::on_postgres() {
        // backup files are SQLite's; PostgreSQL has pg_dump, and the error says so
        let err = backed_up.unwrap_err();
        assert!(
            matches!(&err, RegistryError::Unprocessable { field, message }
                if field == "database" && message.contains("pg_dump")),
            "{err:?}"
        );
    } else {
        backed_up.unwrap();
        assert!(reg.backup(&backup).await.is_err(), "never overwrites");
    }
    reg.delete_landmark(&made.landmark_id).await.unwrap();
    let mut kinds = Vec::new();
    for _ in 0..4 {
        // on a shared database the feed comes from the follower, a moment later
        let event = tokio::time::timeout(std::time::Duration::from_secs(10), feed.recv());
        kinds.push(event.await.expect("an event within 10 s").unwrap().kind);
    }
    assert_eq!(
        kinds,
        [
            EventKind::Created,
            EventKind::Fused,
            EventKind::Rebuilt,
            EventKind::Deleted
        ]
    );

    if crate::support::on_postgres() {
        return;
    }
    // the backup is a working database holding the landmark as it was
    let copy = Registry::open_path(&backup, RegistryConfig::default())
        .await
        .unwrap();
    let restored = copy.get_landmark(&made.landmark_id).await.unwrap();
    assert_eq!(restored.spatiogram, rebuilt.spatiogram);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn export_then_import_reproduces_the_registry() {
    let dir = tempfile::tempdir().unwrap();
    let a = open(&dir).await;
    for object in 0..3u64 {
        let made = a
            .create_landmark(create(
                &format!("pile-{object}"),
                view(object, 0.0, 1),
                None,
            ))
            .await
            .unwrap();
        a.add_aspect(add(
            &made.landmark_id,
            view(object, 120.0, 2),
            Some(120.0),
            "r2",
        ))
        .await
        .unwrap();
    }
    let doc = a.export().await.unwrap();
    // serde_json's float_roundtrip feature makes this exact, so entries match bit for bit
    let text = serde_json::to_string_pretty(&doc).unwrap();
    assert!(text.contains("\"scheme\": \"rgY32\"") && text.contains("\"cov\""));

    let other = tempfile::tempdir().unwrap();
    let b = open(&other).await;
    let parsed: landmark_registry::wire::json::ExportDocument =
        serde_json::from_str(&text).unwrap();
    let report = b.import(parsed.clone()).await.unwrap();
    assert_eq!(report.imported.len(), 3);
    for l in &doc.landmarks {
        let (x, y) = (
            a.get_landmark(&l.landmark_id).await.unwrap(),
            b.get_landmark(&l.landmark_id).await.unwrap(),
        );
        assert_eq!(x.spatiogram, y.spatiogram);
        assert_eq!(x.summary.aspects, y.summary.aspects);
    }
    assert_eq!(
        a.query(query(view(2, 60.0, 9), 3)).await.unwrap(),
        b.query(query(view(2, 60.0, 9), 3)).await.unwrap()
    );
    // importing again changes nothing
    let again = b.import(parsed.clone()).await.unwrap();
    assert_eq!((again.imported.len(), again.skipped_existing.len()), (0, 3));

    // a bad document is rejected as a whole, naming the field
    let mut bad = parsed;
    for l in &mut bad.landmarks {
        l.landmark_id = format!("{}-copy", l.landmark_id);
        for a in &mut l.aspects {
            a.aspect_id = format!("{}-copy", a.aspect_id);
        }
    }
    let renamed = bad.clone();
    bad.landmarks[2].aspects[1].spatiogram.channels[0].bins[0].components[0].cov = vec![0.0; 6];
    let before = b.counts().await.unwrap();
    let err = b.import(bad).await.unwrap_err();
    assert_eq!(
        err.field(),
        Some("landmarks[2].aspects[1].spatiogram.channels[0].bins[0].components[0].cov"),
        "{err}"
    );
    assert_eq!(b.counts().await.unwrap(), before);

    // A landmark id twice in one document: refused naming the second, before any
    // write, so index and database cannot disagree.
    let mut twice = renamed.clone();
    let mut copy = twice.landmarks[0].clone();
    for a in &mut copy.aspects {
        a.aspect_id = format!("{}-again", a.aspect_id);
    }
    twice.landmarks.push(copy);
    let err = b.import(twice).await.unwrap_err();
    assert!(
        matches!(err, RegistryError::InvalidArgument { .. }),
        "{err:?}"
    );
    assert_eq!(err.field(), Some("landmarks[3].landmark_id"), "{err}");
    assert!(err.to_string().contains("landmarks[0]"), "{err}");
    assert_eq!(b.counts().await.unwrap(), before);

    // An export whose landmark ids were changed but not its aspect ids: a conflict
    // naming the aspect (it is stored under the original landmark), never a 500.
    let mut changed = parsed_again(&text);
    changed.landmarks[0].landmark_id = format!("{}-moved", changed.landmarks[0].landmark_id);
    let err = b.import(changed).await.unwrap_err();
    assert!(matches!(err, RegistryError::Conflict { .. }), "{err:?}");
    assert_eq!(
        err.field(),
        Some("landmarks[0].aspects[0].aspect_id"),
        "{err}"
    );
    assert_eq!(b.counts().await.unwrap(), before);
    // and the index agrees with the database: each original still answers itself
    for l in &doc.landmarks {
        let stored = b.get_landmark(&l.landmark_id).await.unwrap();
        let found = b.query(query(stored.spatiogram, 1)).await.unwrap();
        assert_eq!(found.matches[0].landmark_id, l.landmark_id);
    }
}

fn parsed_again(text: &str) -> landmark_registry::wire::json::ExportDocument {
    serde_json::from_str(text).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_damaged_database_is_refused_at_start_up_naming_row_and_column() {
    // SQLite file on either switch: PostgreSQL's column types refuse this damage.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("landmarks.db");
    let id = {
        let registry = Registry::open_path(&path, RegistryConfig::default())
            .await
            .unwrap();
        let made = registry
            .create_landmark(create("cairn", view(3, 0.0, 1), Some(0.0)))
            .await
            .unwrap();
        registry.shutdown().await.unwrap();
        made.landmark_id
    };
    // Another tool wrote text into an integer column (SQLite does not refuse it).
    let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", path.display()))
        .await
        .unwrap();
    sqlx::query("UPDATE landmarks SET version = 'seven' WHERE id = ?")
        .bind(&id)
        .execute(&pool)
        .await
        .unwrap();
    pool.close().await;

    let err = match Registry::open_path(&path, RegistryConfig::default()).await {
        Ok(_) => panic!("a damaged row was accepted"),
        Err(e) => e,
    };
    let chain = format!("{err}: {}", std::error::Error::source(&err).unwrap());
    assert!(chain.contains(&format!("landmarks/{id}")), "{chain}");
    assert!(chain.contains("column version"), "{chain}");

    // The binary says the same and exits with failure instead of panicking.
    let out = crate::support::serve_command(&path).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("corrupt row landmarks/"), "{stderr}");
    assert!(stderr.contains("column version"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// Full descriptors are loaded from the store on demand: with no cache at all a
/// query ranks as with a warm one, `exact` holds, a default result that says it
/// is exact is, and a fused landmark is searched at its new version.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn full_descriptors_load_on_demand_and_follow_new_versions() {
    use landmark_registry::registry::{CompareRequest, SpatiogramRef};
    let dir = tempfile::tempdir().unwrap();
    let path = db_path(&dir);
    let uncached = RegistryConfig {
        descriptor_cache_bytes: 0,
        ..RegistryConfig::default()
    };
    let reg = Registry::open_path(&path, uncached.clone()).await.unwrap();
    let ids = create_piles(&reg, 24).await;
    let probes: Vec<Spatiogram> = (0..4u64).map(|o| view(o * 5, 30.0, 70 + o)).collect();
    let ranked = |r: &landmark_registry::registry::QueryResult| -> Vec<(String, f64)> {
        r.matches
            .iter()
            .map(|m| (m.landmark_id.clone(), m.similarity))
            .collect()
    };
    let mut cold = Vec::new();
    for p in &probes {
        let exact = reg
            .query(QueryRequest {
                exact: Some(true),
                ..query(p.clone(), 5)
            })
            .await
            .unwrap();
        assert!(exact.exact, "exact on request is proven");
        // 24 entries, no more than the full search takes: the default search
        // scores every one, so it is exact and says so
        let default = reg.query(query(p.clone(), 5)).await.unwrap();
        assert!(default.exact, "a default query of 24 entries is proven");
        assert_eq!(ranked(&default), ranked(&exact));
        cold.push(ranked(&exact));
    }
    reg.shutdown().await.unwrap();
    drop(reg);

    let reg = Registry::open_path(&path, RegistryConfig::default())
        .await
        .unwrap();
    for (p, cold) in probes.iter().zip(&cold) {
        let warm = reg
            .query(QueryRequest {
                exact: Some(true),
                ..query(p.clone(), 5)
            })
            .await
            .unwrap();
        assert_eq!(
            &ranked(&warm),
            cold,
            "cached and loaded descriptors rank alike"
        );
    }
    reg.shutdown().await.unwrap();
    drop(reg);

    // A new aspect changes the entry: the query scores the new version, as
    // compare (which reads the store) does.
    let reg = Registry::open_path(&path, uncached).await.unwrap();
    let probe = view(7, 180.0, 5);
    // ρ̂, the measure compare reports
    let before = reg
        .query(QueryRequest {
            exact: Some(true),
            origin_search: Some(false),
            measure: Some("normalized".into()),
            ..query(probe.clone(), 1)
        })
        .await
        .unwrap();
    reg.add_aspect(add(&ids[7], view(7, 180.0, 6), Some(180.0), "r2"))
        .await
        .unwrap();
    let after = reg
        .query(QueryRequest {
            exact: Some(true),
            origin_search: Some(false),
            measure: Some("normalized".into()),
            ..query(probe.clone(), 1)
        })
        .await
        .unwrap();
    assert_eq!(after.matches[0].landmark_id, ids[7]);
    assert!(after.matches[0].similarity > before.matches[0].similarity);
    let compared = reg
        .compare(CompareRequest {
            a: SpatiogramRef::Spatiogram(probe),
            b: SpatiogramRef::Landmark(ids[7].clone()),
            estimate_yaw: Some(true),
        })
        .await
        .unwrap();
    assert!(
        (compared.normalized_similarity - after.matches[0].similarity).abs() < 1e-6,
        "query {} vs compare {}",
        after.matches[0].similarity,
        compared.normalized_similarity
    );
    reg.shutdown().await.unwrap();
}

/// Start-up reads each entry's stored index record instead of recompiling it;
/// a damaged, stale, missing or older-format record is compiled again, and every
/// way gives the same answers.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn start_up_reads_index_records_and_recompiles_bad_ones() {
    let dir = tempfile::tempdir().unwrap();
    let path = db_path(&dir);
    let reg = open(&dir).await;
    let ids = create_piles(&reg, 6).await;
    reg.add_aspect(add(&ids[2], view(2, 90.0, 2), Some(90.0), "r2"))
        .await
        .unwrap();
    let probe = view(2, 45.0, 9);
    let exact = |s: Spatiogram| QueryRequest {
        exact: Some(true),
        ..query(s, 4)
    };
    let before = reg.query(exact(probe.clone())).await.unwrap();
    reg.shutdown().await.unwrap();
    drop(reg);

    let reg = open(&dir).await;
    let stats = reg.startup_stats();
    assert_eq!((stats.from_records, stats.compiled), (6, 0), "{stats:?}");
    assert_eq!(reg.query(exact(probe.clone())).await.unwrap(), before);
    reg.shutdown().await.unwrap();
    drop(reg);

    // Damage one record, make another stale, delete a third, write a fourth in
    // the format before (format 1 had no √n per bin).
    let pool = crate::support::raw_pool(&path).await;
    sqlx::query("UPDATE index_records SET record = $1 WHERE landmark_id = $2")
        .bind(vec![0u8, 0xff])
        .bind(&ids[0])
        .execute(&pool)
        .await
        .unwrap();
    for (sql, id) in [
        (
            "UPDATE index_records SET version = version - 1 WHERE landmark_id = $1",
            &ids[2],
        ),
        ("DELETE FROM index_records WHERE landmark_id = $1", &ids[4]),
        (
            "UPDATE index_records SET format = format - 1 WHERE landmark_id = $1",
            &ids[1],
        ),
    ] {
        sqlx::query(sql).bind(id).execute(&pool).await.unwrap();
    }
    pool.close().await;
    let reg = open(&dir).await;
    let stats = reg.startup_stats();
    assert_eq!((stats.from_records, stats.compiled), (2, 4), "{stats:?}");
    assert_eq!(reg.query(exact(probe.clone())).await.unwrap(), before);
    reg.shutdown().await.unwrap();
    drop(reg);
    // …and their records were stored again.
    let reg = open(&dir).await;
    assert_eq!(reg.startup_stats().compiled, 0);
    reg.shutdown().await.unwrap();
}
