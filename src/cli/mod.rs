//! The command-line side of the binary: a gRPC client for a running server
//! ([`commands`], reading [`frames`] directories, managing [`keys`]), the
//! self-contained [`demo`], certificate generation and the
//! container health check.

pub mod commands;
pub mod curate;
pub mod demo;
pub mod frames;
pub mod keys;
pub mod progress;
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
    #[command(flatten)]
    pub tls: TlsArgs,
    /// TLS server name to verify when it differs from the host in --server.
    #[arg(long)]
    pub tls_name: Option<String>,
    /// Per-call deadline in seconds.
    #[arg(long, default_value_t = 60)]
    pub timeout_secs: u64,
}

/// The client side of TLS, for gRPC and for the health check.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct TlsArgs {
    /// PEM CA that signed the server's certificate (TLS).
    #[arg(long, env = "LANDMARK_CA")]
    pub ca: Option<PathBuf>,
    /// PEM client certificate and key, for servers that require them (mTLS).
    #[arg(long, env = "LANDMARK_CLIENT_CERT", requires = "client_key")]
    pub client_cert: Option<PathBuf>,
    /// PEM private key of --client-cert.
    #[arg(long, env = "LANDMARK_CLIENT_KEY", requires = "client_cert")]
    pub client_key: Option<PathBuf>,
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

/// An error and its causes, `: `-joined, each said once (an error that prints
/// its source too would otherwise repeat it).
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let next = s.to_string();
        if !text.contains(&next) {
            text.push_str(": ");
            text.push_str(&next);
        }
        source = s.source();
    }
    text
}

/// Why `server` could not be reached, and what to check.
pub fn unreachable(server: &str, cause: &str) -> String {
    let mut checks = Vec::new();
    let refused = cause.to_ascii_lowercase().contains("refused");
    if refused {
        checks.push(format!(
            "nothing listens at {server}: is `landmark-registry serve` running there?"
        ));
    } else {
        checks.push("that `landmark-registry serve` is running there".to_string());
    }
    checks.push(
        "the host and port: the gRPC address, which serve prints as `grpc listening on \
         ...` (default 127.0.0.1:50051; 8080 is REST)"
            .to_string(),
    );
    if server.starts_with("https://") {
        checks.push(
            "TLS: the server must speak it (serve --tls-cert/--tls-key), --ca must be the CA \
             that signed its certificate, --tls-name the name in it if not the host, and \
             --client-cert/--client-key when it asks for client certificates"
                .to_string(),
        );
    } else {
        checks.push(
            "the scheme: a TLS server (serve --tls-cert) needs https:// and --ca; http:// is \
             for plaintext"
                .to_string(),
        );
    }
    let mut text = format!("cannot reach {server}: {cause}");
    for c in checks {
        text.push_str("\n  check ");
        text.push_str(&c);
    }
    text
}

impl ClientArgs {
    /// `--server` as a URL: `host:port` alone means plaintext, or TLS when a CA
    /// is given (as the Python client takes it).
    pub fn server_url(&self) -> String {
        match (self.server.contains("://"), &self.tls.ca) {
            (true, _) => self.server.clone(),
            (false, Some(_)) => format!("https://{}", self.server),
            (false, None) => format!("http://{}", self.server),
        }
    }

    pub async fn connect(&self) -> Result<Clients, Error> {
        let server = self.server_url();
        let mut endpoint = Endpoint::from_shared(server.clone())
            .map_err(|e| format!("--server {}: {e}", self.server))?
            .connect_timeout(Duration::from_secs(10))
            .timeout(Duration::from_secs(self.timeout_secs));
        if server.starts_with("https://") {
            let mut tls = ClientTlsConfig::new();
            if let Some(ca) = &self.tls.ca {
                tls = tls.ca_certificate(Certificate::from_pem(read("--ca", ca)?));
            }
            if let (Some(cert), Some(key)) = (&self.tls.client_cert, &self.tls.client_key) {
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
            .map_err(|e| unreachable(&server, &chain(&e)))?;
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

/// A gRPC error as one readable line (code, message, offending field, and for
/// the codes a client can do something about, what to check).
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
    // The connection itself failed. tonic reports that as UNAVAILABLE, or (e.g.
    // plaintext to a TLS port) as UNKNOWN, CANCELLED or INTERNAL with the
    // transport's words; this server never answers UNKNOWN or CANCELLED, and its
    // own INTERNAL says only "internal error".
    let down = match s.code() {
        tonic::Code::Unavailable | tonic::Code::Unknown | tonic::Code::Cancelled => true,
        tonic::Code::Internal => s.message() != "internal error",
        _ => false,
    };
    let hint = match s.code() {
        _ if down => Some(
            "the server is down, stopping or unreachable: check that `landmark-registry \
             serve` is running, and --server: the host, the gRPC port, and the scheme \
             (https:// and --ca for a TLS server, http:// for plaintext)",
        ),
        // the server says "an API key is required" when none came
        tonic::Code::Unauthenticated if s.message().contains("required") => {
            Some("send an API key (--api-key or LANDMARK_API_KEY)")
        }
        tonic::Code::Unauthenticated => {
            Some("the key sent was refused: check it, and whether it was revoked or has expired")
        }
        tonic::Code::DeadlineExceeded => {
            Some("the call took longer than --timeout-secs; raise it for large frames")
        }
        _ => None,
    };
    if let Some(hint) = hint {
        line.push_str(&format!(" ({hint})"));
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
    /// Days the server and client certificates are valid (the CA: 5 years).
    #[arg(long, default_value_t = crate::api::tls::LEAF_DAYS)]
    pub days: i64,
}

pub fn certs(a: CertsArgs) -> Result<(), Error> {
    let made = crate::api::tls::generate(&a.out, &a.hosts, &a.clients, a.days)?;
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
    /// The REST health endpoint (`https://` for a TLS server, with --ca).
    #[arg(long, default_value = "http://127.0.0.1:8080/healthz")]
    pub url: String,
    /// Seconds to wait for the answer.
    #[arg(long, default_value_t = 3)]
    pub timeout_secs: u64,
    #[command(flatten)]
    pub tls: TlsArgs,
}

/// How to speak TLS to a REST server without an HTTP client library.
#[derive(Debug, Clone)]
pub struct TlsClient {
    pub ca: PathBuf,
    pub identity: Option<(PathBuf, PathBuf)>,
}

impl TlsClient {
    fn connector(&self) -> Result<tokio_rustls::TlsConnector, Error> {
        use tokio_rustls::rustls::pki_types::pem::PemObject;
        use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
        use tokio_rustls::rustls::{ClientConfig, RootCertStore};
        let certs = |path: &PathBuf| -> Result<Vec<CertificateDer<'static>>, Error> {
            CertificateDer::pem_file_iter(path)
                .and_then(|it| it.collect::<Result<Vec<_>, _>>())
                .map_err(|e| format!("{}: {e}", path.display()).into())
        };
        let mut roots = RootCertStore::empty();
        for c in certs(&self.ca)? {
            roots.add(c)?;
        }
        let builder = ClientConfig::builder_with_provider(crate::api::tls::provider())
            .with_safe_default_protocol_versions()?
            .with_root_certificates(roots);
        let config = match &self.identity {
            Some((cert, key)) => builder.with_client_auth_cert(
                certs(cert)?,
                PrivateKeyDer::from_pem_file(key).map_err(|e| format!("{}: {e}", key.display()))?,
            )?,
            None => builder.with_no_client_auth(),
        };
        Ok(tokio_rustls::TlsConnector::from(std::sync::Arc::new(
            config,
        )))
    }
}

/// GET `http://` or `https://` URL and return the response's status line.
pub async fn http_status_line(url: &str, tls: Option<&TlsClient>) -> Result<String, Error> {
    use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
    async fn exchange<S: AsyncRead + AsyncWrite + Unpin>(
        mut stream: S,
        host: &str,
        path: &str,
    ) -> std::io::Result<String> {
        stream
            .write_all(
                format!("GET /{path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n")
                    .as_bytes(),
            )
            .await?;
        let mut head = Vec::new();
        stream.read_to_end(&mut head).await?;
        Ok(String::from_utf8_lossy(&head)
            .lines()
            .next()
            .unwrap_or("")
            .to_string())
    }
    let (secure, rest) = match (url.strip_prefix("https://"), url.strip_prefix("http://")) {
        (Some(rest), _) => (true, rest),
        (None, Some(rest)) => (false, rest),
        _ => return Err(format!("{url}: expected an http:// or https:// URL").into()),
    };
    let (host, path) = rest.split_once('/').unwrap_or((rest, ""));
    let tcp = tokio::net::TcpStream::connect(host).await?;
    if !secure {
        return Ok(exchange(tcp, host, path).await?);
    }
    let tls = tls.ok_or("https needs --ca")?;
    let name = host.rsplit_once(':').map_or(host, |(h, _)| h).to_string();
    let server_name = tokio_rustls::rustls::pki_types::ServerName::try_from(name)
        .map_err(|e| format!("{host}: {e}"))?;
    let stream = tls.connector()?.connect(server_name, tcp).await?;
    Ok(exchange(stream, host, path).await?)
}

/// Succeed when the URL answers 200 (the container health check).
pub async fn healthcheck(a: HealthcheckArgs) -> Result<(), Error> {
    let tls = a.tls.ca.clone().map(|ca| TlsClient {
        ca,
        identity: a.tls.client_cert.clone().zip(a.tls.client_key.clone()),
    });
    let status = tokio::time::timeout(
        Duration::from_secs(a.timeout_secs),
        http_status_line(&a.url, tls.as_ref()),
    )
    .await
    .map_err(|_| format!("{}: no answer within {} s", a.url, a.timeout_secs))?
    .map_err(|e| format!("{}: {e}", a.url))?;
    if status.split_whitespace().nth(1) == Some("200") {
        Ok(())
    } else {
        Err(format!("{}: {status}", a.url).into())
    }
}

/// The reply of a gRPC call, or the status as one readable line.
fn rpc<T>(r: Result<tonic::Response<T>, tonic::Status>) -> Result<T, Error> {
    r.map(tonic::Response::into_inner)
        .map_err(|s| status_line(&s).into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_connections_say_what_to_check_and_server_answers_do_not() {
        let check = "check that `landmark-registry serve` is running";
        for s in [
            tonic::Status::unavailable("tcp connect error"),
            tonic::Status::unknown("transport error"),
            tonic::Status::cancelled("operation was canceled"),
            tonic::Status::internal("h2 protocol error: http2 error"),
        ] {
            assert!(status_line(&s).contains(check), "{}", status_line(&s));
        }
        for s in [
            tonic::Status::internal("internal error"),
            tonic::Status::not_found("landmark x not found"),
            tonic::Status::invalid_argument("k: too big"),
        ] {
            assert!(!status_line(&s).contains(check), "{}", status_line(&s));
        }
        let missing =
            tonic::Status::unauthenticated("an API key is required (Authorization: Bearer <key>)");
        assert!(status_line(&missing).contains("send an API key"));
        let refused = tonic::Status::unauthenticated("API key revoked");
        assert!(
            status_line(&refused).contains("refused"),
            "{}",
            status_line(&refused)
        );
        assert!(!status_line(&refused).contains("send an API key"));
    }

    #[test]
    fn a_server_without_a_scheme_is_plaintext_or_tls_with_a_ca() {
        let args = |server: &str, ca: Option<&str>| {
            let mut a = ClientArgs {
                server: server.into(),
                ..ClientArgs::default()
            };
            a.tls.ca = ca.map(PathBuf::from);
            a.server_url()
        };
        assert_eq!(args("127.0.0.1:50051", None), "http://127.0.0.1:50051");
        assert_eq!(
            args("robots.lab:50051", Some("ca.pem")),
            "https://robots.lab:50051"
        );
        assert_eq!(
            args("https://robots.lab:50051", None),
            "https://robots.lab:50051"
        );
    }

    #[test]
    fn a_cause_the_error_already_says_is_not_said_twice() {
        let missing = std::fs::read("/no/such/config.toml").unwrap_err();
        let e = crate::config::ConfigError::Read {
            path: "/no/such/config.toml".into(),
            source: missing,
        };
        let text = chain(&e);
        assert_eq!(text.matches("No such file").count(), 1, "{text}");
    }
}
