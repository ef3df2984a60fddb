//! A child process ingesting under load is killed with SIGKILL; after restart every
//! acknowledged aspect is present and every entry equals the fusion of its aspects.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::Arc;

use landmark_registry::registry::{Registry, RegistryConfig};

use crate::registry::{provenance, view};

const DB_ENV: &str = "LANDMARK_CRASH_TEST_DB";

/// The child: runs only when the parent test starts it with the database path
/// (`--ignored --exact crash::crash_child`); anywhere else it fails, so it never
/// counts as a pass.
#[test]
#[ignore = "run by acknowledged_ingests_survive_sigkill as a child process"]
fn crash_child() {
    let path = std::env::var(DB_ENV).expect(
        "crash_child is the child of acknowledged_ingests_survive_sigkill, which sets the database",
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async move {
        let reg = Arc::new(
            Registry::open_path(path.as_ref(), RegistryConfig::default())
                .await
                .unwrap(),
        );
        let mut ids = Vec::new();
        for object in 0..4u64 {
            let made = reg
                .create_landmark(landmark_registry::registry::CreateLandmarkRequest {
                    label: Some(format!("crash-{object}")),
                    spatiogram: view(object, 0.0, 1),
                    provenance: provenance("crasher"),
                    view_yaw_deg: None,
                    observation_id: None,
                })
                .await
                .unwrap();
            println!("ACK {} {}", made.landmark_id, made.aspect_id);
            ids.push(made.landmark_id);
        }
        std::io::stdout().flush().unwrap();
        let mut tasks = Vec::new();
        for worker in 0..4u64 {
            let reg = reg.clone();
            let ids = ids.clone();
            tasks.push(tokio::spawn(async move {
                for n in 0u64.. {
                    let object = (worker + n) % 4;
                    let az = ((n * 37 + worker * 11) % 360) as f64;
                    let done = reg
                        .add_aspect(landmark_registry::registry::AddAspectRequest {
                            landmark_id: ids[object as usize].clone(),
                            spatiogram: view(object, az, 1000 * worker + n),
                            provenance: provenance(&format!("worker-{worker}")),
                            view_yaw_deg: Some(az),
                            observation_id: None,
                        })
                        .await
                        .unwrap();
                    let mut out = std::io::stdout().lock();
                    writeln!(out, "ACK {} {}", done.landmark_id, done.aspect_id).unwrap();
                    out.flush().unwrap();
                }
            }));
        }
        for t in tasks {
            t.await.unwrap();
        }
    });
}

#[test]
fn acknowledged_ingests_survive_sigkill() {
    let dir = tempfile::tempdir().unwrap();
    let db = crate::support::test_db(dir.path(), "crash.db");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "crash::crash_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(DB_ENV, &db)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut acked = Vec::new();
    let reader = BufReader::new(child.stdout.take().unwrap());
    for line in reader.lines() {
        let line = line.unwrap();
        if let Some(rest) = line.strip_prefix("ACK ") {
            let mut parts = rest.split(' ');
            acked.push((
                parts.next().unwrap().to_string(),
                parts.next().unwrap().to_string(),
            ));
            if acked.len() == 60 {
                break;
            }
        }
    }
    child.kill().unwrap(); // SIGKILL: no destructors, no checkpoint
    child.wait().unwrap();
    assert_eq!(
        acked.len(),
        60,
        "the child acknowledged ingests before it was killed"
    );

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let reg = Registry::open_path(&db, RegistryConfig::default())
            .await
            .unwrap();
        let mut landmarks: Vec<String> = acked.iter().map(|(l, _)| l.clone()).collect();
        landmarks.sort();
        landmarks.dedup();
        let mut present = 0;
        for id in &landmarks {
            let stored = reg.store().aspects_of(id).await.unwrap();
            let stored_ids: Vec<&str> = stored.iter().map(|a| a.info.id.as_str()).collect();
            for (_, aspect) in acked.iter().filter(|(l, _)| l == id) {
                assert!(
                    stored_ids.contains(&aspect.as_str()),
                    "acknowledged aspect {aspect} was lost"
                );
                present += 1;
            }
            let detail = reg.get_landmark(id).await.unwrap();
            assert_eq!(detail.summary.aspects as usize, stored.len());
            // the entry is what a rebuild from the stored aspects gives
            assert_eq!(detail.spatiogram, reg.rebuild(id).await.unwrap().spatiogram);
        }
        assert_eq!(present, 60);
    });
}
