//! Starting and stopping the service: the registry on its SQLite file, the REST
//! and gRPC servers on their listeners (port 0 picks a free port), optionally
//! TLS, authentication and request ids on both, graceful shutdown that lets
//! in-flight requests finish and checkpoints SQLite.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tower_http::classify::GrpcFailureClass;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::{DefaultOnResponse, TraceLayer};

use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tokio_stream::wrappers::TcpListenerStream;

use super::admin::AdminApi;
use super::conn::{self, ConnectionLimits};
use super::error::grpc_server_fault;
use super::grpc::GrpcApi;
use super::http::{self, AppState, HttpConfig};
pub use super::tls::TlsFiles;
use super::tls::{TlsError, TlsListener, TlsMaterial};
use crate::auth::Authenticator;
use crate::registry::{Registry, RegistryConfig, RegistryError};
use crate::wire::pb::landmark_admin_server::LandmarkAdminServer;
use crate::wire::pb::landmark_registry_server::LandmarkRegistryServer;
use crate::wire::FILE_DESCRIPTOR_SET;

/// Everything `serve` needs (SPEC §9 flags map onto these fields).
#[derive(Debug, Clone, PartialEq)]
pub struct ServerConfig {
    pub db: PathBuf,
    pub http_addr: SocketAddr,
    pub grpc_addr: SocketAddr,
    pub registry: RegistryConfig,
    pub http: HttpConfig,
    /// REST connection timeouts and cap.
    pub connections: ConnectionLimits,
    /// TLS on both ports when set.
    pub tls: Option<TlsFiles>,
    /// Require API keys even on loopback while no key exists.
    pub require_keys: bool,
    /// How often keys changed by other processes are picked up.
    pub key_reload: Duration,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            db: PathBuf::from("landmarks.db"),
            http_addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            grpc_addr: SocketAddr::from(([127, 0, 0, 1], 50051)),
            registry: RegistryConfig::default(),
            http: HttpConfig::default(),
            connections: ConnectionLimits::default(),
            tls: None,
            require_keys: false,
            key_reload: Duration::from_secs(5),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error(transparent)]
    Registry(#[from] RegistryError),
    #[error(transparent)]
    Tls(#[from] TlsError),
    #[error(
        "refusing to listen on {addr} with no API keys: anyone who can reach it could \
         write and delete. Create an admin key first \
         (`landmark-registry keys create --db <db> --role admin --name <you>`) or listen on loopback"
    )]
    Insecure { addr: SocketAddr },
    #[error("server failed: {0}")]
    Server(String),
}

/// A running service.
pub struct Server {
    pub http_addr: SocketAddr,
    pub grpc_addr: SocketAddr,
    pub registry: Arc<Registry>,
    pub auth: Arc<Authenticator>,
    /// Whether both ports speak TLS.
    pub tls: bool,
    ready: Arc<AtomicBool>,
    key_reload_task: JoinHandle<()>,
    stop: watch::Sender<bool>,
    http_task: JoinHandle<()>,
    grpc_task: JoinHandle<Result<(), tonic::transport::Error>>,
}

/// gRPC's accepted connections with TCP_NODELAY. tonic sets it only on listeners
/// it binds itself. With Nagle's algorithm on, the small frames that end an
/// HTTP/2 response wait for the client's delayed ACK. Measured with
/// `cargo bench --bench load`: gRPC p50 92 ms against REST's 77 ms on the same
/// queries (BENCHMARKS.md, "Fleet scale").
fn without_nagle(
    listener: TcpListener,
) -> impl tokio_stream::Stream<Item = std::io::Result<tokio::net::TcpStream>> {
    use tokio_stream::StreamExt;
    TcpListenerStream::new(listener).map(|accepted| {
        let stream = accepted?;
        // a connection that keeps Nagle still works: not worth refusing it
        if let Err(e) = stream.set_nodelay(true) {
            tracing::debug!(error = %e, "TCP_NODELAY not set on a gRPC connection");
        }
        Ok(stream)
    })
}

async fn bind(addr: SocketAddr) -> Result<TcpListener, ServeError> {
    TcpListener::bind(addr)
        .await
        .map_err(|source| ServeError::Bind { addr, source })
}

/// A span per request carrying its id (set from `x-request-id` or generated),
/// so every log line of a request can be found from the id the client saw.
fn request_span<B>(req: &axum::http::Request<B>) -> tracing::Span {
    let id = req
        .headers()
        .get("x-request-id")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("-");
    tracing::info_span!("request", request_id = %id, method = %req.method(), path = %req.uri().path())
}

/// A gRPC call that did not end OK: a client error (NOT_FOUND, INVALID_ARGUMENT,
/// ...) at INFO like REST's 4xx, a server fault at ERROR ([`grpc_server_fault`]).
fn log_grpc_failure(class: GrpcFailureClass, latency: Duration, _: &tracing::Span) {
    let latency = format!("{} ms", latency.as_millis());
    match class {
        GrpcFailureClass::Code(code) => {
            let code = tonic::Code::from_i32(code.get());
            let name = super::error::grpc_code_name(code);
            if grpc_server_fault(code) {
                tracing::error!(code = %name, %latency, "response failed");
            } else {
                tracing::info!(code = %name, %latency, "request refused");
            }
        }
        GrpcFailureClass::Error(error) => tracing::error!(%error, %latency, "response failed"),
    }
}

/// tonic refuses a message above `max_decoding_message_size` with OUT_OF_RANGE;
/// REST answers the same thing (a body above `limits.max_request_bytes`) with
/// 413, which maps to RESOURCE_EXHAUSTED: one answer on both transports.
fn oversized_is_resource_exhausted<B>(mut res: axum::http::Response<B>) -> axum::http::Response<B> {
    let Some(status) = tonic::Status::from_header_map(res.headers()) else {
        return res;
    };
    if status.code() == tonic::Code::OutOfRange
        && status.message().contains("message length too large")
    {
        let mapped = tonic::Status::resource_exhausted(format!(
            "request: {} (limits.max_request_bytes, plus 64 KiB of framing)",
            status.message()
        ));
        let _ = mapped.add_header(res.headers_mut());
    }
    res
}

/// Keys are checked against memory; pick up changes made by other processes.
fn spawn_key_reload(auth: Arc<Authenticator>, every: Duration) -> JoinHandle<()> {
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(every);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            if let Err(e) = auth.reload().await {
                tracing::warn!(error = %e, "reloading API keys failed; keeping the previous set");
            }
        }
    })
}

impl Server {
    pub async fn start(config: ServerConfig) -> Result<Server, ServeError> {
        let tls = config.tls.as_ref().map(TlsMaterial::load).transpose()?;
        let registry = Arc::new(Registry::open_path(&config.db, config.registry.clone()).await?);
        let auth = Authenticator::load(registry.store().clone(), config.require_keys).await?;
        for addr in [config.http_addr, config.grpc_addr] {
            if !addr.ip().is_loopback() {
                if auth.active_keys() == 0 {
                    registry.shutdown().await?;
                    return Err(ServeError::Insecure { addr });
                }
                auth.require();
            }
        }
        if !auth.required() {
            tracing::warn!("no API keys: every local caller is trusted as admin (loopback only)");
        }
        let http_listener = bind(config.http_addr).await?;
        let grpc_listener = bind(config.grpc_addr).await?;
        let http_addr = http_listener
            .local_addr()
            .map_err(|e| ServeError::Server(e.to_string()))?;
        let grpc_addr = grpc_listener
            .local_addr()
            .map_err(|e| ServeError::Server(e.to_string()))?;
        let ready = Arc::new(AtomicBool::new(true));
        let (stop, stopped) = watch::channel(false);

        let state = AppState {
            registry: registry.clone(),
            auth: auth.clone(),
            ready: ready.clone(),
        };
        let app = http::router(state, &config.http).layer(
            tower::ServiceBuilder::new()
                .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
                .layer(
                    TraceLayer::new_for_http()
                        .make_span_with(request_span::<axum::body::Body>)
                        .on_response(DefaultOnResponse::new().level(tracing::Level::INFO)),
                )
                .layer(PropagateRequestIdLayer::x_request_id()),
        );
        let mut http_stop = stopped.clone();
        let http_shutdown = async move {
            let _ = http_stop.wait_for(|s| *s).await;
        };
        let limits = config.connections;
        let http_task = match &tls {
            None => tokio::spawn(conn::serve(http_listener, app, limits, http_shutdown)),
            Some(material) => {
                let listener = TlsListener::new(http_listener, material.rest_config()?)
                    .map_err(|e| ServeError::Server(e.to_string()))?;
                tokio::spawn(conn::serve(listener, app, limits, http_shutdown))
            }
        };

        // gRPC messages carry frames: allow what REST allows, plus framing.
        let max_message = config.http.max_request_bytes + 64 * 1024;
        let api = LandmarkRegistryServer::new(GrpcApi::new(registry.clone(), auth.clone()))
            .max_decoding_message_size(max_message)
            .max_encoding_message_size(max_message);
        let admin = LandmarkAdminServer::new(AdminApi::new(registry.clone(), auth.clone()))
            .max_decoding_message_size(max_message)
            .max_encoding_message_size(max_message);
        let (health_reporter, health) = tonic_health::server::health_reporter();
        health_reporter
            .set_serving::<LandmarkRegistryServer<GrpcApi>>()
            .await;
        let reflection = tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(FILE_DESCRIPTOR_SET)
            .build_v1()
            .map_err(|e| ServeError::Server(e.to_string()))?;
        let mut grpc_stop = stopped;
        let mut builder = tonic::transport::Server::builder();
        if let Some(material) = &tls {
            builder = builder
                .tls_config(material.grpc_config())
                .map_err(|e| ServeError::Tls(TlsError::Config(e.to_string())))?;
        }
        let interceptor_auth = auth.clone();
        let authenticate = move |mut req: tonic::Request<()>| {
            let credential = crate::auth::credential(|name| {
                req.metadata().get(name).and_then(|v| v.to_str().ok())
            })
            .map_err(super::error::to_status)?
            .map(str::to_string);
            let principal = interceptor_auth
                .authenticate(credential.as_deref(), req.remote_addr())
                .map_err(super::error::to_status)?;
            req.extensions_mut().insert(principal);
            Ok(req)
        };
        let mut grpc = builder.layer(
            tower::ServiceBuilder::new()
                .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
                .layer(
                    TraceLayer::new_for_grpc()
                        .make_span_with(request_span::<tonic::body::Body>)
                        .on_response(DefaultOnResponse::new().level(tracing::Level::INFO))
                        .on_failure(log_grpc_failure),
                )
                .layer(PropagateRequestIdLayer::x_request_id())
                .layer(tower::util::MapResponseLayer::new(
                    oversized_is_resource_exhausted,
                ))
                .layer(tonic::service::InterceptorLayer::new(authenticate)),
        );
        let grpc_task = tokio::spawn(async move {
            grpc.add_service(health)
                .add_service(reflection)
                .add_service(api)
                .add_service(admin)
                .serve_with_incoming_shutdown(without_nagle(grpc_listener), async move {
                    let _ = grpc_stop.wait_for(|s| *s).await;
                })
                .await
        });
        let key_reload_task = spawn_key_reload(auth.clone(), config.key_reload);
        Ok(Server {
            http_addr,
            grpc_addr,
            registry,
            auth,
            tls: tls.is_some(),
            ready,
            key_reload_task,
            stop,
            http_task,
            grpc_task,
        })
    }

    /// Stop accepting, let in-flight requests finish, checkpoint the database.
    pub async fn shutdown(self) -> Result<(), ServeError> {
        self.ready.store(false, Ordering::Relaxed);
        self.key_reload_task.abort();
        // Feeds never finish on their own: end them so in-flight requests can drain.
        self.registry.begin_shutdown();
        let _ = self.stop.send(true);
        self.http_task
            .await
            .map_err(|e| ServeError::Server(e.to_string()))?;
        let grpc = self
            .grpc_task
            .await
            .map_err(|e| ServeError::Server(e.to_string()))?;
        grpc.map_err(|e| ServeError::Server(e.to_string()))?;
        self.registry.shutdown().await?;
        Ok(())
    }
}

/// Resolves on SIGINT (Ctrl-C) or SIGTERM.
pub async fn termination_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term =
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(s) => s,
                Err(_) => {
                    let _ = ctrl_c.await;
                    return;
                }
            };
        tokio::select! {
            _ = ctrl_c => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
}

#[cfg(test)]
mod tests {
    use std::num::NonZeroI32;
    use std::sync::{Arc, Mutex};

    use super::*;

    #[derive(Clone, Default)]
    struct Captured(Arc<Mutex<Vec<u8>>>);

    impl std::io::Write for Captured {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[tokio::test]
    async fn grpc_connections_are_accepted_without_nagle() {
        use tokio_stream::StreamExt;
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let client = tokio::net::TcpStream::connect(addr).await.unwrap();
        assert!(!client.nodelay().unwrap(), "a fresh socket has Nagle on");
        let mut incoming = Box::pin(without_nagle(listener));
        let accepted = incoming.next().await.unwrap().unwrap();
        assert!(accepted.nodelay().unwrap());
    }

    /// The log line of one failed gRPC call.
    fn logged(class: GrpcFailureClass) -> String {
        let out = Captured::default();
        let writer = out.clone();
        let subscriber = tracing_subscriber::fmt()
            .with_writer(move || writer.clone())
            .with_ansi(false)
            .with_max_level(tracing::Level::TRACE)
            .finish();
        tracing::subscriber::with_default(subscriber, || {
            log_grpc_failure(class, Duration::from_millis(3), &tracing::Span::none())
        });
        let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
        text
    }

    fn code(code: tonic::Code) -> GrpcFailureClass {
        GrpcFailureClass::Code(NonZeroI32::new(code as i32).unwrap())
    }

    #[test]
    fn client_errors_log_at_info_server_faults_at_error() {
        for client in [
            tonic::Code::NotFound,
            tonic::Code::InvalidArgument,
            tonic::Code::PermissionDenied,
        ] {
            let line = logged(code(client));
            assert!(line.contains(" INFO "), "{line}");
            assert!(
                line.contains(&super::super::error::grpc_code_name(client)),
                "{line}"
            );
        }
        for fault in [tonic::Code::Internal, tonic::Code::Unavailable] {
            let line = logged(code(fault));
            assert!(line.contains("ERROR"), "{line}");
        }
        let line = logged(GrpcFailureClass::Error("connection reset".into()));
        assert!(
            line.contains("ERROR") && line.contains("connection reset"),
            "{line}"
        );
    }
}
