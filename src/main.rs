//! The `landmark-registry` binary (SPEC §9).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use landmark_registry::api::server::{termination_signal, Server, ServerConfig};

#[derive(Parser)]
#[command(
    name = "landmark-registry",
    version,
    about = "A landmark registry for robot teams"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the service: REST and gRPC over the SQLite registry.
    Serve(ServeArgs),
}

#[derive(clap::Args)]
struct ServeArgs {
    /// SQLite database file (created if missing).
    #[arg(long, env = "LANDMARK_DB", default_value = "landmarks.db")]
    db: PathBuf,
    /// REST listen address (port 0 picks a free port).
    #[arg(long, env = "LANDMARK_HTTP", default_value = "127.0.0.1:8080")]
    http: SocketAddr,
    /// gRPC listen address (port 0 picks a free port).
    #[arg(long, env = "LANDMARK_GRPC", default_value = "127.0.0.1:50051")]
    grpc: SocketAddr,
}

fn init_logging() {
    let filter =
        tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into());
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

async fn serve(args: ServeArgs) -> Result<(), Box<dyn std::error::Error>> {
    let config = ServerConfig {
        db: args.db,
        http_addr: args.http,
        grpc_addr: args.grpc,
        ..ServerConfig::default()
    };
    let server = Server::start(config).await?;
    // One line each, so scripts can find the bound ports (SPEC §9).
    println!("http listening on {}", server.http_addr);
    println!("grpc listening on {}", server.grpc_addr);
    termination_signal().await;
    tracing::info!("shutting down: finishing in-flight requests");
    server.shutdown().await?;
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging();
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
    let result = runtime.block_on(async {
        match cli.command {
            Command::Serve(args) => serve(args).await,
        }
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
