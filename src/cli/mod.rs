//! The command-line side of the binary: a gRPC client for a running server
//! ([`client`]), the self-contained [`demo`], certificate generation and the
//! container health check.

pub mod client;
pub mod demo;
pub mod table;

use std::path::PathBuf;
use std::time::Duration;

use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint, Identity};

use crate::wire::pb::landmark_admin_client::LandmarkAdminClient;
use crate::wire::pb::landmark_registry_client::LandmarkRegistryClient;

pub type Error = Box<dyn std::error::Error>;

/// How to reach a server (every client command takes these).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ClientArgs {
    /// gRPC address of the server (`https://` for TLS).
    #[arg(
        long,
        env = "LANDMARK_SERVER",
        default_value = "http://127.0.0.1:50051"
    )]
    pub server: String,
    /// API key (`lmk_…`); needed once the server has keys.
    #[arg(long, env = "LANDMARK_API_KEY", hide_env_values = true)]
    pub api_key: Option<String>,
    /// PEM CA that signed the server's certificate (TLS).
    #[arg(long, env = "LANDMARK_CA")]
    pub ca: Option<PathBuf>,
    /// PEM client certificate and key, for servers that require them (mTLS).
    #[arg(long, env = "LANDMARK_CLIENT_CERT", requires = "client_key")]
    pub client_cert: Option<PathBuf>,
    #[arg(long, env = "LANDMARK_CLIENT_KEY", requires = "client_cert")]
    pub client_key: Option<PathBuf>,
    /// TLS server name to verify when it differs from the host in --server.
    #[arg(long)]
    pub tls_name: Option<String>,
    /// Per-call deadline in seconds.
    #[arg(long, default_value_t = 60)]
    pub timeout_secs: u64,
}

/// Adds the API key to every call.
#[derive(Clone)]
pub struct ApiKey(Option<MetadataValue<Ascii>>);

impl tonic::service::Interceptor for ApiKey {
    fn call(&mut self, mut req: tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> {
        if let Some(v) = &self.0 {
            req.metadata_mut().insert("authorization", v.clone());
        }
        Ok(req)
    }
}

pub type Registry = LandmarkRegistryClient<InterceptedService<Channel, ApiKey>>;
pub type Admin = LandmarkAdminClient<InterceptedService<Channel, ApiKey>>;

/// Both clients over one connection.
pub struct Clients {
    pub registry: Registry,
    pub admin: Admin,
}

fn read(what: &str, path: &PathBuf) -> Result<Vec<u8>, Error> {
    std::fs::read(path).map_err(|e| format!("{what} {}: {e}", path.display()).into())
}

impl ClientArgs {
    pub async fn connect(&self) -> Result<Clients, Error> {
        let mut endpoint = Endpoint::from_shared(self.server.clone())
            .map_err(|e| format!("--server {}: {e}", self.server))?
            .connect_timeout(Duration::from_secs(10))
            .timeout(Duration::from_secs(self.timeout_secs));
        if self.server.starts_with("https://") {
            let mut tls = ClientTlsConfig::new();
            if let Some(ca) = &self.ca {
                tls = tls.ca_certificate(Certificate::from_pem(read("--ca", ca)?));
            }
            if let (Some(cert), Some(key)) = (&self.client_cert, &self.client_key) {
                tls = tls.identity(Identity::from_pem(
                    read("--client-cert", cert)?,
                    read("--client-key", key)?,
                ));
            }
            if let Some(name) = &self.tls_name {
                tls = tls.domain_name(name.clone());
            }
            endpoint = endpoint.tls_config(tls)?;
        }
        let channel = endpoint
            .connect()
            .await
            .map_err(|e| format!("cannot reach {}: {e}", self.server))?;
        let key = match &self.api_key {
            Some(k) => Some(
                format!("Bearer {}", k.trim())
                    .parse()
                    .map_err(|_| "--api-key: not a valid header value")?,
            ),
            None => None,
        };
        let interceptor = ApiKey(key);
        // Frames are large: allow what the server allows by default.
        let max = 40 * 1024 * 1024;
        Ok(Clients {
            registry: LandmarkRegistryClient::with_interceptor(
                channel.clone(),
                interceptor.clone(),
            )
            .max_decoding_message_size(max)
            .max_encoding_message_size(max),
            admin: LandmarkAdminClient::with_interceptor(channel, interceptor)
                .max_decoding_message_size(max)
                .max_encoding_message_size(max),
        })
    }
}

/// A gRPC error as one readable line (code, message, offending field).
pub fn status_line(s: &tonic::Status) -> String {
    use tonic_types::StatusExt;
    let mut line = format!("{:?}: {}", s.code(), s.message());
    if let Some(bad) = s.get_details_bad_request() {
        for v in bad.field_violations {
            if !line.contains(&v.field) {
                line.push_str(&format!(" [{}]", v.field));
            }
        }
    }
    line
}

#[derive(clap::Args, Debug, Clone)]
pub struct CertsArgs {
    /// Directory for ca.pem, server.pem/.key and one <name>.pem/.key per client.
    #[arg(long, default_value = "certs")]
    pub out: PathBuf,
    /// Names the server certificate is valid for (repeatable).
    #[arg(long = "host", default_values_t = vec!["localhost".to_string(), "127.0.0.1".to_string()])]
    pub hosts: Vec<String>,
    /// A client certificate per name, e.g. a robot id (repeatable).
    #[arg(long = "client")]
    pub clients: Vec<String>,
}

pub fn certs(a: CertsArgs) -> Result<(), Error> {
    let made = crate::api::tls::generate(&a.out, &a.hosts, &a.clients)?;
    println!("CA certificate     {}", made.ca_cert.display());
    println!("server certificate {}", made.server_cert.display());
    println!("server key         {}", made.server_key.display());
    for (cert, key) in &made.client_certs {
        println!("client             {} {}", cert.display(), key.display());
    }
    println!(
        "serve with: landmark-registry serve --tls-cert {} --tls-key {}{}",
        made.server_cert.display(),
        made.server_key.display(),
        if a.clients.is_empty() {
            String::new()
        } else {
            format!(" --tls-client-ca {}", made.ca_cert.display())
        }
    );
    Ok(())
}

#[derive(clap::Args, Debug, Clone)]
pub struct HealthcheckArgs {
    /// The REST health endpoint (plain HTTP).
    #[arg(long, default_value = "http://127.0.0.1:8080/healthz")]
    pub url: String,
    #[arg(long, default_value_t = 3)]
    pub timeout_secs: u64,
}

/// GET a plain-HTTP URL and succeed on status 200; no HTTP client library needed.
pub async fn healthcheck(a: HealthcheckArgs) -> Result<(), Error> {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let rest = a
        .url
        .strip_prefix("http://")
        .ok_or("--url: only http:// is supported (check TLS servers over gRPC health)")?;
    let (host, path) = rest.split_once('/').unwrap_or((rest, ""));
    let work = async {
        let mut stream = tokio::net::TcpStream::connect(host).await?;
        stream
            .write_all(
                format!("GET /{path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n")
                    .as_bytes(),
            )
            .await?;
        let mut head = vec![0u8; 64];
        let n = stream.read(&mut head).await?;
        Ok::<_, std::io::Error>(String::from_utf8_lossy(&head[..n]).to_string())
    };
    let head = tokio::time::timeout(Duration::from_secs(a.timeout_secs), work)
        .await
        .map_err(|_| format!("{}: no answer within {} s", a.url, a.timeout_secs))?
        .map_err(|e| format!("{}: {e}", a.url))?;
    let status = head.lines().next().unwrap_or("");
    if status.split_whitespace().nth(1) == Some("200") {
        Ok(())
    } else {
        Err(format!("{}: {status}", a.url).into())
    }
}
