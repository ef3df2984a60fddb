//! TLS for both transports (rustls with the ring provider): the certificate and
//! key, optionally a CA whose client certificates are then required (mTLS), and
//! a generator of a private CA with server and client certificates for labs
//! that have no PKI of their own.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;
use tokio_rustls::rustls;
use tokio_rustls::rustls::pki_types::pem::PemObject;
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
use tokio_rustls::server::TlsStream;
use tokio_rustls::TlsAcceptor;

/// Where the PEM files are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    pub cert: PathBuf,
    pub key: PathBuf,
    /// When set, clients must present a certificate signed by this CA.
    pub client_ca: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    #[error("tls.{field} ({path}): {message}")]
    File {
        field: &'static str,
        path: PathBuf,
        message: String,
    },
    #[error("tls: {0}")]
    Config(String),
}

/// The PEM contents, read once and checked.
#[derive(Clone)]
pub struct TlsMaterial {
    cert_pem: Vec<u8>,
    key_pem: Vec<u8>,
    client_ca_pem: Option<Vec<u8>>,
    certs: Vec<CertificateDer<'static>>,
    client_roots: Option<Vec<CertificateDer<'static>>>,
}

fn read(field: &'static str, path: &Path) -> Result<Vec<u8>, TlsError> {
    std::fs::read(path).map_err(|e| TlsError::File {
        field,
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

fn certificates(
    field: &'static str,
    path: &Path,
    pem: &[u8],
) -> Result<Vec<CertificateDer<'static>>, TlsError> {
    let certs = CertificateDer::pem_slice_iter(pem)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| TlsError::File {
            field,
            path: path.to_path_buf(),
            message: format!("not a PEM certificate file: {e}"),
        })?;
    if certs.is_empty() {
        return Err(TlsError::File {
            field,
            path: path.to_path_buf(),
            message: "contains no certificate".into(),
        });
    }
    Ok(certs)
}

/// ring rather than aws-lc-rs: aws-lc needs cmake and a long C build, which a
/// fresh machine does not have. (rustls flags ring's provider as lacking
/// post-quantum key exchange; classical X25519/P-256 is what robots speak today.)
#[allow(deprecated)]
pub fn provider() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

impl TlsMaterial {
    pub fn load(files: &TlsFiles) -> Result<Self, TlsError> {
        let cert_pem = read("cert", &files.cert)?;
        let key_pem = read("key", &files.key)?;
        let certs = certificates("cert", &files.cert, &cert_pem)?;
        PrivateKeyDer::from_pem_slice(&key_pem).map_err(|e| TlsError::File {
            field: "key",
            path: files.key.clone(),
            message: format!("not a PEM private key: {e}"),
        })?;
        let (client_ca_pem, client_roots) = match &files.client_ca {
            Some(path) => {
                let pem = read("client_ca", path)?;
                let roots = certificates("client_ca", path, &pem)?;
                (Some(pem), Some(roots))
            }
            None => (None, None),
        };
        let material = Self {
            cert_pem,
            key_pem,
            client_ca_pem,
            certs,
            client_roots,
        };
        // Build once now so that a key that does not match the certificate is
        // reported at start-up, not at the first handshake.
        material.rest_config()?;
        Ok(material)
    }

    /// The REST server's rustls configuration (HTTP/1.1).
    pub fn rest_config(&self) -> Result<Arc<rustls::ServerConfig>, TlsError> {
        let key = PrivateKeyDer::from_pem_slice(&self.key_pem)
            .map_err(|e| TlsError::Config(e.to_string()))?;
        let builder = rustls::ServerConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()
            .map_err(|e| TlsError::Config(e.to_string()))?;
        let builder = match &self.client_roots {
            Some(roots) => {
                let mut store = rustls::RootCertStore::empty();
                for root in roots {
                    store
                        .add(root.clone())
                        .map_err(|e| TlsError::Config(format!("client_ca: {e}")))?;
                }
                let verifier = rustls::server::WebPkiClientVerifier::builder_with_provider(
                    Arc::new(store),
                    provider(),
                )
                .build()
                .map_err(|e| TlsError::Config(format!("client_ca: {e}")))?;
                builder.with_client_cert_verifier(verifier)
            }
            None => builder.with_no_client_auth(),
        };
        let mut config = builder
            .with_single_cert(self.certs.clone(), key)
            .map_err(|e| TlsError::Config(format!("cert and key do not fit: {e}")))?;
        config.alpn_protocols = vec![b"http/1.1".to_vec()];
        Ok(Arc::new(config))
    }

    /// The gRPC server's TLS configuration (tonic builds its own rustls config).
    pub fn grpc_config(&self) -> tonic::transport::ServerTlsConfig {
        let config = tonic::transport::ServerTlsConfig::new().identity(
            tonic::transport::Identity::from_pem(&self.cert_pem, &self.key_pem),
        );
        match &self.client_ca_pem {
            Some(ca) => config.client_ca_root(tonic::transport::Certificate::from_pem(ca)),
            None => config,
        }
    }
}

/// A listener whose connections have completed a TLS handshake. Handshakes run
/// in their own tasks (a slow client cannot stall others) with a time limit.
pub struct TlsListener {
    accepted: mpsc::Receiver<(TlsStream<TcpStream>, SocketAddr)>,
    local: SocketAddr,
}

const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

impl TlsListener {
    pub fn new(listener: TcpListener, config: Arc<rustls::ServerConfig>) -> std::io::Result<Self> {
        let local = listener.local_addr()?;
        let acceptor = TlsAcceptor::from(config);
        let (tx, accepted) = mpsc::channel(64);
        tokio::spawn(async move {
            loop {
                let (tcp, peer) = match listener.accept().await {
                    Ok(c) => c,
                    Err(e) => {
                        // Out of file descriptors and the like: back off, keep serving.
                        tracing::warn!(error = %e, "accept failed");
                        tokio::time::sleep(Duration::from_millis(50)).await;
                        continue;
                    }
                };
                if tx.is_closed() {
                    break;
                }
                let acceptor = acceptor.clone();
                let tx = tx.clone();
                tokio::spawn(async move {
                    match tokio::time::timeout(HANDSHAKE_TIMEOUT, acceptor.accept(tcp)).await {
                        Ok(Ok(stream)) => {
                            let _ = tx.send((stream, peer)).await;
                        }
                        Ok(Err(e)) => tracing::warn!(%peer, error = %e, "TLS handshake failed"),
                        Err(_) => tracing::warn!(%peer, "TLS handshake timed out"),
                    }
                });
            }
        });
        Ok(Self { accepted, local })
    }
}

impl axum::serve::Listener for TlsListener {
    type Io = TlsStream<TcpStream>;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        match self.accepted.recv().await {
            Some(c) => c,
            // The accept loop only ends with the runtime; never resolve.
            None => std::future::pending().await,
        }
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        Ok(self.local)
    }
}

/// The peer address of a REST connection, plain or TLS.
#[derive(Debug, Clone, Copy)]
pub struct Peer(pub SocketAddr);

/// The files [`generate`] writes.
#[derive(Debug, Clone)]
pub struct GeneratedCerts {
    pub ca_cert: PathBuf,
    pub server_cert: PathBuf,
    pub server_key: PathBuf,
    pub client_certs: Vec<(PathBuf, PathBuf)>,
}

/// How long generated certificates are valid: the CA for `CA_DAYS`, server and
/// client certificates for `days` (the `certs --days` flag, *default*
/// [`LEAF_DAYS`]); all from a day ago, so a robot whose clock lags a little
/// accepts them. Renew by generating a new set before they expire.
pub const CA_DAYS: i64 = 5 * 365;
pub const LEAF_DAYS: i64 = 397;

/// Write `contents` to `path`; private keys (`secret`) are readable by their
/// owner only (0600), created so from the start, never widened afterwards.
fn write_file(path: &Path, contents: &str, secret: bool) -> std::io::Result<()> {
    use std::io::Write;
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    if secret {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut file = options.open(path)?;
    #[cfg(unix)]
    if secret {
        // an existing file keeps its mode on open: narrow it too
        use std::os::unix::fs::PermissionsExt;
        file.set_permissions(std::fs::Permissions::from_mode(0o600))?;
    }
    file.write_all(contents.as_bytes())
}

/// A private CA (`ca.pem`), a server certificate for `hosts` (`server.pem`,
/// `server.key`) and one client certificate per name (`<name>.pem`, `<name>.key`),
/// the leaves valid for `days`. The CA key is not kept: issue new certificates by
/// generating a new set.
pub fn generate(
    dir: &Path,
    hosts: &[String],
    clients: &[String],
    days: i64,
) -> Result<GeneratedCerts, TlsError> {
    use rcgen::{
        BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer,
        KeyPair, KeyUsagePurpose,
    };
    if !(1..=CA_DAYS).contains(&days) {
        return Err(TlsError::Config(format!(
            "--days: {days} is not within 1..={CA_DAYS} (the CA's own lifetime)"
        )));
    }
    let fail = |e: rcgen::Error| TlsError::Config(format!("certificate generation: {e}"));
    let write = |name: &str, contents: &str| -> Result<PathBuf, TlsError> {
        let path = dir.join(name);
        write_file(&path, contents, name.ends_with(".key")).map_err(|e| TlsError::File {
            field: "out",
            path: path.clone(),
            message: e.to_string(),
        })?;
        Ok(path)
    };
    let now = time::OffsetDateTime::now_utc();
    let valid = |params: &mut CertificateParams, days: i64| {
        params.not_before = now - time::Duration::days(1);
        params.not_after = now + time::Duration::days(days);
    };
    std::fs::create_dir_all(dir).map_err(|e| TlsError::File {
        field: "out",
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut ca_params = CertificateParams::new(Vec::<String>::new()).map_err(fail)?;
    ca_params
        .distinguished_name
        .push(DnType::CommonName, "landmark-registry private CA");
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca_params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    valid(&mut ca_params, CA_DAYS);
    let ca_key = KeyPair::generate().map_err(fail)?;
    let ca_cert = ca_params.self_signed(&ca_key).map_err(fail)?;
    let issuer = Issuer::new(ca_params, ca_key);

    let leaf = |names: Vec<String>, cn: &str, usage: ExtendedKeyUsagePurpose| {
        let mut params = CertificateParams::new(names).map_err(fail)?;
        params.distinguished_name.push(DnType::CommonName, cn);
        params.extended_key_usages = vec![usage];
        valid(&mut params, days);
        let key = KeyPair::generate().map_err(fail)?;
        let cert = params.signed_by(&key, &issuer).map_err(fail)?;
        Ok::<_, TlsError>((cert.pem(), key.serialize_pem()))
    };
    let (server_pem, server_key) = leaf(
        hosts.to_vec(),
        hosts.first().map(String::as_str).unwrap_or("localhost"),
        ExtendedKeyUsagePurpose::ServerAuth,
    )?;
    let mut client_certs = Vec::new();
    for name in clients {
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        {
            return Err(TlsError::Config(format!(
                "client name `{name}`: letters, digits, . _ - only"
            )));
        }
        let (pem, key) = leaf(Vec::new(), name, ExtendedKeyUsagePurpose::ClientAuth)?;
        client_certs.push((
            write(&format!("{name}.pem"), &pem)?,
            write(&format!("{name}.key"), &key)?,
        ));
    }
    Ok(GeneratedCerts {
        ca_cert: write("ca.pem", &ca_cert.pem())?,
        server_cert: write("server.pem", &server_pem)?,
        server_key: write("server.key", &server_key)?,
        client_certs,
    })
}
