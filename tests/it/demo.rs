//! The demo (the README's first tour) as a test: two robots, API keys, raw pairs
//! from another camera and light, and the numbers it prints.

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn demo_recognises_landmarks_across_robots() {
    let dir = tempfile::tempdir().unwrap();
    let report = landmark_registry::cli::demo::run(landmark_registry::cli::demo::DemoArgs {
        out: dir.path().to_path_buf(),
        landmarks: 3,
        recipe: "tuned".into(),
    })
    .await
    .unwrap();
    assert_eq!(report.aspects_stored, 12);
    assert_eq!(report.queries.len(), 12);
    let n = report.labels.len();
    for i in 0..n {
        for j in 0..n {
            assert!(
                (0.0..=1.0 + 1e-9).contains(&report.matrix[i][j]),
                "{:?}",
                report.matrix
            );
        }
    }
    eprintln!(
        "demo: top-1 {}/12, median yaw error {:.3}°, matrix {:?}",
        report.top1_correct, report.median_yaw_error_deg, report.matrix
    );
    // Seeded renders, deterministic matching and search: every query is right
    // (BENCHMARKS.md, "Demo"); one miss is a regression.
    assert_eq!(report.top1_correct, 12, "top-1 {}/12", report.top1_correct);
    // Queries sit midway (45°) between enrolled views. Seeded and deterministic:
    // measured 4.074° (2026-12-25; under the recognition goal of issue 4, 5°).
    // A change that moves it must update it here knowingly.
    assert!(
        (report.median_yaw_error_deg - 4.074).abs() < 0.01,
        "median yaw error {} (measured 4.074)",
        report.median_yaw_error_deg
    );
    let diagonal = (0..n)
        .map(|i| report.matrix[i][i])
        .fold(f64::INFINITY, f64::min);
    let off = (0..n)
        .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
        .map(|(i, j)| report.matrix[i][j])
        .fold(0.0, f64::max);
    assert!(
        diagonal > off,
        "every landmark is most similar to itself: {:?}",
        report.matrix
    );
    assert!(dir.path().join("svg/similarity_matrix.svg").exists());
    assert!(dir
        .path()
        .join("frames/robot_b/kiosk_az045/right.png")
        .exists());
}
