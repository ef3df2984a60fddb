//! Prometheus metrics: request counts and latencies per operation and transport,
//! plus gauges of what the registry holds (set when `/metrics` is scraped).

use std::future::Future;
use std::sync::OnceLock;
use std::time::Instant;

use metrics_exporter_prometheus::{PrometheusBuilder, PrometheusHandle};

use crate::auth::Principal;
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

/// The caller that the authentication layer attached to a gRPC request
/// (anonymous if none: authorisation then refuses).
pub fn caller<T>(req: &tonic::Request<T>) -> Principal {
    req.extensions()
        .get::<Principal>()
        .cloned()
        .unwrap_or_else(Principal::anonymous)
}

/// Run one operation if the caller's role allows it, counting and timing it.
pub async fn observe<T>(
    transport: Transport,
    operation: &'static str,
    caller: &Principal,
    work: impl Future<Output = Result<T, RegistryError>>,
) -> Result<T, RegistryError> {
    handle();
    let start = Instant::now();
    let result = match caller.authorize(operation) {
        Ok(()) => work.await,
        Err(refused) => Err(refused),
    };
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
    operation: &'static str,
    outcome: &'static str,
    elapsed: std::time::Duration,
) {
    handle();
    metrics::counter!(
        "landmark_requests_total",
        "transport" => transport.as_str(),
        "operation" => operation,
        "outcome" => outcome
    )
    .increment(1);
    metrics::histogram!(
        "landmark_request_duration_seconds",
        "transport" => transport.as_str(),
        "operation" => operation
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
