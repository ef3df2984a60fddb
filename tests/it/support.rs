//! The one way the server tests start a server (zero-to-production's `spawn_app`):
//! the real server on port 0 over a temp-file database, with a REST client, a gRPC
//! client and, when asked, API keys of every role created before it starts.

use std::path::PathBuf;

use landmark_registry::api::http::HttpConfig;
use landmark_registry::api::server::{ServeError, Server, ServerConfig};
use landmark_registry::auth::Role;
use landmark_registry::cli::keys::create_key_on;
use landmark_registry::cli::ApiKey;
use landmark_registry::wire::pb::landmark_admin_client::LandmarkAdminClient;
use landmark_registry::wire::pb::landmark_registry_client::LandmarkRegistryClient;
use serde_json::Value;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Channel;

/// Keys made on the database file before the server starts (auth is then on).
#[derive(Debug, Clone, Default)]
pub struct TestKeys {
    pub admin: String,
    pub viewer: String,
    /// A robot key for robot id `robot_a`.
    pub robot: String,
}

pub type KeyedRegistryClient = LandmarkRegistryClient<InterceptedService<Channel, ApiKey>>;
pub type KeyedAdminClient = LandmarkAdminClient<InterceptedService<Channel, ApiKey>>;

pub struct App {
    pub server: Server,
    pub base: String,
    pub http: reqwest::Client,
    /// gRPC without a key (connects on first use, so TLS servers work too).
    pub grpc: LandmarkRegistryClient<Channel>,
    pub keys: Option<TestKeys>,
    pub db: PathBuf,
    pub dir: tempfile::TempDir,
}

/// The settings every test server starts from: port 0 on loopback, the database
/// and the backup directory in `dir`.
pub fn test_config(dir: &std::path::Path) -> ServerConfig {
    ServerConfig {
        db: dir.join("registry.db"),
        http_addr: "127.0.0.1:0".parse().unwrap(),
        grpc_addr: "127.0.0.1:0".parse().unwrap(),
        registry: landmark_registry::registry::RegistryConfig {
            backup_dir: dir.join("backups"),
            ..Default::default()
        },
        ..ServerConfig::default()
    }
}

/// Start a server on `dir` with [`test_config`] changed by `edit`.
pub async fn start_app(
    dir: tempfile::TempDir,
    edit: impl FnOnce(&mut ServerConfig),
) -> Result<App, ServeError> {
    let mut config = test_config(dir.path());
    edit(&mut config);
    let db = config.db.clone();
    let server = Server::start(config).await?;
    let scheme = if server.tls { "https" } else { "http" };
    let grpc = LandmarkRegistryClient::new(
        Channel::from_shared(format!("http://{}", server.grpc_addr))
            .unwrap()
            .connect_lazy(),
    )
    .max_decoding_message_size(64 << 20)
    .max_encoding_message_size(64 << 20);
    Ok(App {
        base: format!("{scheme}://{}", server.http_addr),
        server,
        http: reqwest::Client::new(),
        grpc,
        keys: None,
        db,
        dir,
    })
}

pub async fn spawn_app() -> App {
    spawn_app_configured(|_| {}).await
}

pub async fn spawn_app_with(http: HttpConfig) -> App {
    spawn_app_configured(|c| c.http = http).await
}

pub async fn spawn_app_configured(edit: impl FnOnce(&mut ServerConfig)) -> App {
    start_app(tempfile::tempdir().unwrap(), edit).await.unwrap()
}

/// A server with an admin, a viewer and a robot (`robot_a`) key.
pub async fn spawn_secured_app() -> App {
    let dir = tempfile::tempdir().unwrap();
    let db = test_config(dir.path()).db;
    let keys = TestKeys {
        admin: create_key_on(&db, "ops", Role::Admin, None).await.unwrap(),
        viewer: create_key_on(&db, "dashboard", Role::Viewer, None)
            .await
            .unwrap(),
        robot: create_key_on(&db, "rover a", Role::Robot, Some("robot_a"))
            .await
            .unwrap(),
    };
    let mut app = start_app(dir, |_| {}).await.unwrap();
    app.keys = Some(keys);
    app
}

impl App {
    pub fn keys(&self) -> &TestKeys {
        self.keys.as_ref().expect("started with spawn_secured_app")
    }

    /// Shut the server down gracefully and hand back its directory (to restart
    /// on the same database).
    pub async fn stop(self) -> tempfile::TempDir {
        self.server.shutdown().await.unwrap();
        self.dir
    }

    /// A REST call with an optional bearer key: status and JSON body (or the body
    /// as a JSON string when it is not JSON).
    pub async fn rest(
        &self,
        method: &str,
        path: &str,
        key: Option<&str>,
        body: Option<Value>,
    ) -> (u16, Value) {
        let url = format!("{}{path}", self.base);
        let method = reqwest::Method::from_bytes(method.as_bytes()).unwrap();
        let mut req = self.http.request(method, url);
        if let Some(k) = key {
            req = req.bearer_auth(k);
        }
        if let Some(b) = body {
            req = req.json(&b);
        }
        let resp = req.send().await.unwrap();
        let status = resp.status().as_u16();
        let text = resp.text().await.unwrap();
        (
            status,
            serde_json::from_str(&text).unwrap_or(Value::String(text)),
        )
    }

    /// gRPC clients (registry and admin) sending `key`, as the CLI connects.
    pub async fn grpc_as(&self, key: Option<&str>) -> (KeyedRegistryClient, KeyedAdminClient) {
        let args = landmark_registry::cli::ClientArgs {
            server: format!("http://{}", self.server.grpc_addr),
            api_key: key.map(str::to_string),
            timeout_secs: 30,
            ..Default::default()
        };
        let c = args.connect().await.unwrap();
        (c.registry, c.admin)
    }
}
