//! Prometheus metrics: request counts and latencies per operation and transport,
//! plus gauges of what the registry holds (set when `/metrics` is scraped).

use std::future::Future;
use std::sync::OnceLock;
use std::time::Instant;

use metrics_exporter_prometheus::{PrometheusBuilder, PrometheusHandle};

use crate::auth::Operation;
use crate::registry::RegistryError;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    Grpc,
    Http,
}

impl Transport {
    fn as_str(self) -> &'static str {
        match self {
            Transport::Grpc => "grpc",
            Transport::Http => "http",
        }
    }
}

/// The process-wide recorder (installed on first use; one per process).
pub fn handle() -> &'static PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE.get_or_init(|| {
        PrometheusBuilder::new()
            .set_buckets(&[
                0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
            ])
            .expect("static, non-empty bucket list")
            .install_recorder()
            .expect("the only metrics recorder of this process")
    })
}

/// Run one operation, counting and timing it with its outcome. (Whether the
/// caller may run it is the transport's to decide, before or inside `work`.)
pub async fn observe<T>(
    transport: Transport,
    operation: Operation,
    work: impl Future<Output = Result<T, RegistryError>>,
) -> Result<T, RegistryError> {
    let start = Instant::now();
    let result = work.await;
    let outcome = match &result {
        Ok(_) => "ok",
        Err(e) => e.code(),
    };
    record(transport, operation, outcome, start.elapsed());
    result
}

/// Count one call of `operation` and its outcome (`ok` or the error's code).
pub fn record(
    transport: Transport,
    operation: Operation,
    outcome: &'static str,
    elapsed: std::time::Duration,
) {
    handle();
    metrics::counter!(
        "landmark_requests_total",
        "transport" => transport.as_str(),
        "operation" => operation.name(),
        "outcome" => outcome
    )
    .increment(1);
    metrics::histogram!(
        "landmark_request_duration_seconds",
        "transport" => transport.as_str(),
        "operation" => operation.name()
    )
    .record(elapsed.as_secs_f64());
}

/// The exposition text, after refreshing the registry gauges.
pub fn render(landmarks: usize, index_bytes: usize) -> String {
    let h = handle();
    metrics::gauge!("landmark_landmarks_stored").set(landmarks as f64);
    metrics::gauge!("landmark_index_bytes").set(index_bytes as f64);
    h.render()
}
