//! The command line as a new user meets it (issue 32): hints for the flags people
//! reach for first, and errors that say their cause once.

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_landmark-registry"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn serve_port_says_what_the_listen_flags_are() {
    let out = run(&["serve", "--port", "8080"]);
    assert!(!out.status.success());
    let text = stderr(&out);
    assert!(
        text.contains("--http ADDR") && text.contains("--grpc ADDR"),
        "{text}"
    );
}

#[test]
fn query_takes_top_for_k() {
    let out = run(&["query", "--top", "3", "/no/such/probe.json"]);
    assert!(!out.status.success());
    let text = stderr(&out);
    assert!(!text.contains("unexpected argument"), "{text}");
    assert!(text.contains("/no/such/probe.json"), "{text}");
}

#[test]
fn a_missing_config_file_says_its_cause_once() {
    let out = run(&["serve", "--config", "/no/such/landmark-registry.toml"]);
    assert!(!out.status.success());
    let text = stderr(&out);
    assert_eq!(text.matches("No such file").count(), 1, "{text}");
}

/// The same files ingested again add nothing and say so (their observation ids
/// are derived from their content).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_ingest_of_the_same_files_says_already_ingested() {
    let app = crate::support::spawn_app().await;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("pile.json");
    let json = crate::api::spatiogram_json(&crate::registry::view(1, 0.0, 1));
    std::fs::write(&file, json.to_string()).unwrap();
    let server = format!("{}", app.server.grpc_addr);
    let ingest = || {
        let (server, file) = (server.clone(), file.clone());
        tokio::task::spawn_blocking(move || {
            run(&[
                "ingest",
                "--server",
                &server,
                "--sensor",
                "cam",
                "--robot",
                "r1",
                file.to_str().unwrap(),
            ])
        })
    };
    let first = ingest().await.unwrap();
    assert!(first.status.success(), "{}", stderr(&first));
    let first = String::from_utf8_lossy(&first.stdout).into_owned();
    assert!(!first.contains("already"), "{first}");
    let second = ingest().await.unwrap();
    assert!(second.status.success(), "{}", stderr(&second));
    let second = String::from_utf8_lossy(&second.stdout).into_owned();
    assert!(second.contains("already"), "{second}");
    assert!(second.contains("1 of 1 already ingested"), "{second}");
    app.server.shutdown().await.unwrap();
}
