//! Query options over the transports.

use serde_json::{json, Value};
use synth::random::single_gaussian;

use landmark_registry::wire::spatiogram_to_pb;

use crate::support::spawn_app;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn origin_search_is_a_query_option_on_rest() {
    let app = spawn_app().await;
    let post = |path: &str, body: Value| {
        app.http
            .post(format!("{}{path}", app.base))
            .json(&body)
            .send()
    };
    let body = json!({
        "label": "cairn 11",
        "spatiogram": serde_json::to_value(spatiogram_to_pb(&single_gaussian(11, 8))).unwrap(),
        "robot_id": "robot_a", "sensor_id": "stereo"
    });
    let made: Value = post("/v1/landmarks", body)
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    // The stored spatiogram seen with its origin 0.2 m off (on the search grid):
    // only the origin search brings it back to similarity 1.
    let probe = single_gaussian(11, 8).translated([0.2, 0.0, -0.2]).unwrap();
    let spatiogram = serde_json::to_value(spatiogram_to_pb(&probe)).unwrap();
    let mut similarity = std::collections::HashMap::new();
    for origin_search in [false, true] {
        let query = json!({"spatiogram": spatiogram, "k": 1, "origin_search": origin_search});
        let r: Value = post("/v1/query", query)
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        assert_eq!(r["matches"][0]["landmark_id"], made["landmark_id"]);
        similarity.insert(
            origin_search,
            r["matches"][0]["similarity"].as_f64().unwrap(),
        );
    }
    assert!((similarity[&true] - 1.0).abs() < 1e-9, "{similarity:?}");
    assert!(similarity[&false] < 0.95, "{similarity:?}");
    let contradiction =
        json!({"spatiogram": spatiogram, "origin_search": true, "estimate_yaw": false});
    let refused = post("/v1/query", contradiction).await.unwrap();
    assert_eq!(refused.status(), 400);
    let body: Value = refused.json().await.unwrap();
    assert_eq!(body["error"]["details"]["field"], "origin_search");
    app.server.shutdown().await.unwrap();
}
