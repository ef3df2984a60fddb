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

/// The environment variable that switches the suite to PostgreSQL: the URL of a
/// server's maintenance database (e.g. `postgres://postgres@127.0.0.1:54329/postgres`,
/// options such as `?sslmode=verify-full&sslrootcert=ca.pem` allowed), on which
/// each test gets a database of its own.
pub const POSTGRES_SWITCH: &str = "LANDMARK_TEST_POSTGRES";

/// Where a test keeps database `name` of its temp dir `dir`: that SQLite file,
/// or, when [`POSTGRES_SWITCH`] is set, a PostgreSQL database made for this
/// dir and name (the same one each time, so a test can reopen it).
pub fn test_db(dir: &std::path::Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    let Some(server) = std::env::var(POSTGRES_SWITCH)
        .ok()
        .filter(|s| !s.is_empty())
    else {
        return path;
    };
    use sha2::Digest;
    let digest = sha2::Sha256::digest(path.to_string_lossy().as_bytes());
    let hex: String = digest[..8].iter().map(|b| format!("{b:02x}")).collect();
    let database = format!("t{}_{hex}", std::process::id());
    let output = std::process::Command::new("psql")
        .args([server.as_str(), "-v", "ON_ERROR_STOP=1", "-qc"])
        .arg(format!("CREATE DATABASE {database}"))
        .output()
        .expect("psql runs (install PostgreSQL's client: tests/postgres/install.sh)");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success() || stderr.contains("already exists"),
        "creating test database {database} on {server}: {stderr}"
    );
    // the connection options (`?sslmode=…`) apply to every test database
    let (path, options) = server.split_once('?').unwrap_or((&server, ""));
    let (base, _) = path
        .rsplit_once('/')
        .expect("LANDMARK_TEST_POSTGRES is a postgres:// URL ending in a database name");
    let options = if options.is_empty() {
        String::new()
    } else {
        format!("?{options}")
    };
    PathBuf::from(format!("{base}/{database}{options}"))
}

/// A plain connection to a test's database, to damage or age rows as another
/// tool would (statements with `$N` placeholders work on both engines).
pub async fn raw_pool(db: &std::path::Path) -> sqlx::AnyPool {
    sqlx::any::install_default_drivers();
    let url = match db.to_str() {
        Some(s) if s.starts_with("postgres") => s.to_string(),
        _ => format!("sqlite://{}", db.display()),
    };
    sqlx::AnyPool::connect(&url).await.unwrap()
}

/// Whether the suite runs on PostgreSQL ([`POSTGRES_SWITCH`]).
pub fn on_postgres() -> bool {
    std::env::var(POSTGRES_SWITCH).is_ok_and(|s| !s.is_empty())
}

/// The settings every test server starts from: port 0 on loopback, the database
/// ([`test_db`]) and the backup directory in `dir`.
pub fn test_config(dir: &std::path::Path) -> ServerConfig {
    ServerConfig {
        db: test_db(dir, "registry.db"),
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

/// A `serve` child process, killed when dropped: a test that panics does not
/// leave its server running (one that did held `.ci/run`'s build lock, which the
/// child inherits, until it was killed by hand).
pub struct ServerProcess(std::process::Child);

impl std::ops::Deref for ServerProcess {
    type Target = std::process::Child;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl std::ops::DerefMut for ServerProcess {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.0
    }
}

impl Drop for ServerProcess {
    fn drop(&mut self) {
        // already killed and reaped by most tests: both errors are expected then
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `landmark-registry serve` on `db`, ports picked by the OS.
pub fn serve_command(db: &std::path::Path) -> std::process::Command {
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_landmark-registry"));
    command
        .args([
            "serve",
            "--http",
            "127.0.0.1:0",
            "--grpc",
            "127.0.0.1:0",
            "--db",
        ])
        .arg(db);
    command
}

/// A `landmark-registry serve` child process on `db` (ports picked by the OS,
/// `env` added to its environment), and its REST base URL.
pub fn serve_process(db: &std::path::Path, env: &[(&str, String)]) -> (ServerProcess, String) {
    use std::io::BufRead;
    let mut child = ServerProcess(
        serve_command(db)
            .env("RUST_LOG", "warn")
            .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut lines = std::io::BufReader::new(child.0.stdout.take().unwrap()).lines();
    let http = loop {
        let line = lines.next().expect("serve prints its addresses").unwrap();
        if let Some(addr) = line.strip_prefix("http listening on ") {
            break format!("http://{addr}");
        }
    };
    // keep reading so the process never blocks on a full pipe
    std::thread::spawn(move || for _ in lines {});
    (child, http)
}
