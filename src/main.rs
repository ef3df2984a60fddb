//! The `landmark-registry` binary (SPEC §9): `serve`, the `demo`, and a client
//! for a running server (over gRPC). The work is in the library (`cli`, `config`,
//! `api::server`); this file parses arguments and reports errors.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use landmark_registry::api::server::{termination_signal, Server};
use landmark_registry::cli::{self, commands, keys};
use landmark_registry::config::{Config, Flag, LogFormat, Sources};

#[derive(Parser)]
#[command(
    name = "landmark-registry",
    version,
    about = "A landmark registry for robot teams: mixture-of-Gaussians terrain spatiograms"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the service: REST and gRPC over the SQLite registry.
    Serve(ServeArgs),
    /// A self-contained tour: embedded server, two robots, fused views, queries.
    Demo(cli::demo::DemoArgs),
    /// Ingest frames (images + meta.json) or a spatiogram JSON; a folder ingests every frame in it.
    Ingest(commands::IngestArgs),
    /// Top-k landmarks similar to a spatiogram JSON or a frame.
    Query(commands::QueryArgs),
    /// List landmarks.
    List(commands::ListArgs),
    /// One landmark with its aspects.
    Show(commands::ShowArgs),
    /// Similarity and yaw between two landmarks (ids) or spatiogram JSON files.
    Compare(commands::CompareArgs),
    /// Export every landmark with its aspects as JSON.
    Export(commands::ExportArgs),
    /// Import an export document.
    Import(commands::ImportArgs),
    /// Write a landmark's spatiogram as SVG (covariance ellipses per bin).
    Render(commands::RenderArgs),
    /// An online backup into the server's backup directory.
    Backup(commands::BackupArgs),
    /// Admin fixes to the map: delete or move one aspect, merge two landmarks.
    Curate(cli::curate::CurateArgs),
    /// Manage API keys (on a running server, or directly on a database file).
    Keys(keys::KeysArgs),
    /// Generate a private CA with server and client certificates for TLS.
    Certs(cli::CertsArgs),
    /// Exit 0 if the server's /healthz answers 200 (for container health checks).
    Healthcheck(cli::HealthcheckArgs),
}

#[derive(clap::Args)]
struct ServeArgs {
    /// TOML config file (see `serve --print-config` for every key).
    #[arg(long, env = "LANDMARK_CONFIG")]
    config: Option<PathBuf>,
    /// Database: a SQLite file (created if missing) or a PostgreSQL URL
    /// (`postgres://user@host/db`, shared by several `serve` processes) [default: landmarks.db].
    #[arg(long)]
    db: Option<String>,
    /// REST listen address; port 0 picks a free port [default: 127.0.0.1:8080].
    #[arg(long)]
    http: Option<String>,
    /// gRPC listen address; port 0 picks a free port [default: 127.0.0.1:50051].
    #[arg(long)]
    grpc: Option<String>,
    /// Log format: text or json.
    #[arg(long)]
    log_format: Option<String>,
    /// PEM certificate chain: serve TLS on both ports (with --tls-key).
    #[arg(long)]
    tls_cert: Option<String>,
    /// PEM private key of --tls-cert (PKCS#8, PKCS#1 or SEC1).
    #[arg(long)]
    tls_key: Option<String>,
    /// PEM CA: require client certificates it signed.
    #[arg(long)]
    tls_client_ca: Option<String>,
    /// Require API keys even on loopback.
    #[arg(long)]
    require_keys: bool,
    /// Any config key, e.g. `--set pipeline.z_threshold_m=0.8` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Print the effective configuration (defaults < file < env < flags) and exit.
    #[arg(long)]
    print_config: bool,
}

impl ServeArgs {
    fn sources(&self) -> Result<Sources, String> {
        let mut flags = Vec::new();
        let named = [
            ("--db", "db", &self.db),
            ("--http", "http", &self.http),
            ("--grpc", "grpc", &self.grpc),
            ("--log-format", "log.format", &self.log_format),
            ("--tls-cert", "tls.cert", &self.tls_cert),
            ("--tls-key", "tls.key", &self.tls_key),
            ("--tls-client-ca", "tls.client_ca", &self.tls_client_ca),
        ];
        for (flag, key, value) in named {
            if let Some(v) = value {
                flags.push(Flag::named(flag, key, v.clone()));
            }
        }
        if self.require_keys {
            flags.push(Flag::named("--require-keys", "auth.require_keys", "true"));
        }
        for pair in &self.set {
            let (k, v) = pair
                .split_once('=')
                .ok_or_else(|| format!("--set {pair}: expected KEY=VALUE"))?;
            flags.push(Flag::set(k.trim(), v));
        }
        Ok(Sources {
            file: self.config.clone(),
            text: None,
            env: Sources::process_env(),
            flags,
        })
    }
}

fn init_logging(format: LogFormat, filter: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(filter));
    use std::io::IsTerminal;
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr);
    match format {
        LogFormat::Json => builder.json().flatten_event(true).init(),
        LogFormat::Text => builder.init(),
    }
}

type AnyError = Box<dyn std::error::Error>;

async fn serve(config: Config) -> Result<(), AnyError> {
    let server = Server::start(config.server_config()?).await?;
    // One line each, exactly so, so scripts can find the bound ports (SPEC §9).
    println!("http listening on {}", server.http_addr);
    println!("grpc listening on {}", server.grpc_addr);
    if server.tls {
        tracing::info!("both ports speak TLS only");
    }
    termination_signal().await;
    tracing::info!("shutting down: finishing in-flight requests");
    server.shutdown().await?;
    tracing::info!("stopped; database checkpointed");
    Ok(())
}

async fn run(command: Command) -> Result<(), AnyError> {
    match command {
        Command::Serve(args) => {
            let config = Config::load(&args.sources()?)?;
            if args.print_config {
                print!("{}", config.to_toml());
                return Ok(());
            }
            init_logging(config.log.format, &config.log.filter);
            serve(config).await
        }
        other => {
            init_logging(LogFormat::Text, "warn");
            match other {
                Command::Serve(_) => unreachable!("handled above"),
                Command::Demo(a) => cli::demo::run(a).await.map(|_| ()),
                Command::Ingest(a) => commands::ingest(a).await,
                Command::Query(a) => commands::query(a).await,
                Command::List(a) => commands::list(a).await,
                Command::Show(a) => commands::show(a).await,
                Command::Compare(a) => commands::compare(a).await,
                Command::Export(a) => commands::export(a).await,
                Command::Import(a) => commands::import(a).await,
                Command::Render(a) => commands::render(a).await,
                Command::Backup(a) => commands::backup(a).await,
                Command::Curate(a) => cli::curate::curate(a).await,
                Command::Keys(a) => keys::keys(a).await,
                Command::Certs(a) => cli::certs(a),
                Command::Healthcheck(a) => cli::healthcheck(a).await,
            }
        }
    }
}

/// Large buffers (a frame's decoded images, the matcher's cost volume) come from
/// the OS and go back to it when freed. By default glibc raises its mmap
/// threshold after the first large free, so later frames' buffers come from the
/// heap arenas, which keep their pages: six frames at once under CPU contention
/// then peaked 40–120 MiB higher than with the threshold fixed (BENCHMARKS.md,
/// "Frame memory"). Setting the threshold also turns that adjustment off.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn return_large_buffers_to_the_os() {
    const THRESHOLD_BYTES: libc::c_int = 128 * 1024;
    // SAFETY: mallopt only sets an allocator parameter; called before any thread
    // of ours starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, THRESHOLD_BYTES);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn return_large_buffers_to_the_os() {}

/// What a flag users reach for first is called here, when clap has no
/// suggestion of its own.
fn misspelt_flag_tip(e: &clap::Error) -> Option<&'static str> {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if e.kind() != ErrorKind::UnknownArgument {
        return None;
    }
    let Some(ContextValue::String(arg)) = e.get(ContextKind::InvalidArg) else {
        return None;
    };
    match arg.split('=').next().unwrap_or_default() {
        "--port" | "-p" => Some(
            "the listen addresses are --http ADDR (REST, default 127.0.0.1:8080) and \
             --grpc ADDR (gRPC, default 127.0.0.1:50051); port 0 picks a free one",
        ),
        "--url" | "--host" | "--addr" => {
            Some("the server is --server URL (e.g. http://127.0.0.1:50051, or host:port)")
        }
        _ => None,
    }
}

fn main() -> ExitCode {
    return_large_buffers_to_the_os();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let tip = misspelt_flag_tip(&e);
            let _ = e.print();
            if let Some(tip) = tip {
                eprintln!("\n  tip: {tip}");
            }
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("cannot start the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(cli.command)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The whole cause chain: "internal error" alone would not say that the
            // database file is damaged, or which row.
            eprintln!("error: {}", cli::chain(e.as_ref()));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// Every flag and argument of every subcommand says what it is for.
    #[test]
    fn every_flag_has_help() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for arg in cmd.get_arguments() {
                let id = arg.get_id().as_str();
                if id == "help" || id == "version" {
                    continue;
                }
                if arg.get_help().is_none() && arg.get_long_help().is_none() {
                    missing.push(format!("{path} {id}"));
                }
            }
            for sub in cmd.get_subcommands() {
                if sub.get_about().is_none() {
                    missing.push(format!("{path} {} (the command)", sub.get_name()));
                }
                walk(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        let cli = super::Cli::command();
        cli.clone().debug_assert();
        walk(&cli, "landmark-registry", &mut missing);
        assert!(missing.is_empty(), "no help: {missing:#?}");
    }
}
