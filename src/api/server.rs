//! Starting and stopping the service: the registry on its SQLite file, the REST
//! and gRPC servers on their listeners (port 0 picks a free port), graceful
//! shutdown that lets in-flight requests finish and checkpoints SQLite.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tokio_stream::wrappers::TcpListenerStream;

use super::admin::AdminApi;
use super::grpc::GrpcApi;
use super::http::{self, AppState, HttpConfig};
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
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            db: PathBuf::from("landmarks.db"),
            http_addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            grpc_addr: SocketAddr::from(([127, 0, 0, 1], 50051)),
            registry: RegistryConfig::default(),
            http: HttpConfig::default(),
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
    #[error("server failed: {0}")]
    Server(String),
}

/// A running service.
pub struct Server {
    pub http_addr: SocketAddr,
    pub grpc_addr: SocketAddr,
    pub registry: Arc<Registry>,
    ready: Arc<AtomicBool>,
    stop: watch::Sender<bool>,
    http_task: JoinHandle<std::io::Result<()>>,
    grpc_task: JoinHandle<Result<(), tonic::transport::Error>>,
}

async fn bind(addr: SocketAddr) -> Result<TcpListener, ServeError> {
    TcpListener::bind(addr)
        .await
        .map_err(|source| ServeError::Bind { addr, source })
}

impl Server {
    pub async fn start(config: ServerConfig) -> Result<Server, ServeError> {
        let registry = Arc::new(Registry::open_path(&config.db, config.registry.clone()).await?);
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
            ready: ready.clone(),
        };
        let app = http::router(state, &config.http);
        let mut http_stop = stopped.clone();
        let http_task = tokio::spawn(async move {
            axum::serve(http_listener, app)
                .with_graceful_shutdown(async move {
                    let _ = http_stop.wait_for(|s| *s).await;
                })
                .await
        });

        // gRPC messages carry frames: allow what REST allows, plus framing.
        let max_message = config.http.max_request_bytes + 64 * 1024;
        let api = LandmarkRegistryServer::new(GrpcApi::new(registry.clone()))
            .max_decoding_message_size(max_message)
            .max_encoding_message_size(max_message);
        let admin = LandmarkAdminServer::new(AdminApi::new(registry.clone()))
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
        let grpc_task = tokio::spawn(async move {
            tonic::transport::Server::builder()
                .add_service(health)
                .add_service(reflection)
                .add_service(api)
                .add_service(admin)
                .serve_with_incoming_shutdown(TcpListenerStream::new(grpc_listener), async move {
                    let _ = grpc_stop.wait_for(|s| *s).await;
                })
                .await
        });
        Ok(Server {
            http_addr,
            grpc_addr,
            registry,
            ready,
            stop,
            http_task,
            grpc_task,
        })
    }

    /// Stop accepting, let in-flight requests finish, checkpoint the database.
    pub async fn shutdown(self) -> Result<(), ServeError> {
        self.ready.store(false, Ordering::Relaxed);
        // Feeds never finish on their own: end them so in-flight requests can drain.
        self.registry.begin_shutdown();
        let _ = self.stop.send(true);
        let http = self
            .http_task
            .await
            .map_err(|e| ServeError::Server(e.to_string()))?;
        let grpc = self
            .grpc_task
            .await
            .map_err(|e| ServeError::Server(e.to_string()))?;
        http.map_err(|e| ServeError::Server(e.to_string()))?;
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
