//! The `landmark-registry` binary (SPEC §9).

use std::process::ExitCode;

const USAGE: &str = "usage: landmark-registry <command>

commands:
  serve     run the service (placeholder until the API lands)
  help      show this message";

fn main() -> ExitCode {
    let command = std::env::args().nth(1);
    match command.as_deref() {
        Some("serve") => {
            println!(
                "landmark-registry {}: the gRPC/REST service is not built yet; \
                 the spatiogram core is available as the `landmark_registry` library.",
                env!("CARGO_PKG_VERSION")
            );
            ExitCode::SUCCESS
        }
        Some("help") | Some("--help") | Some("-h") | None => {
            println!("{USAGE}");
            ExitCode::SUCCESS
        }
        Some(other) => {
            eprintln!("unknown command {other:?}\n\n{USAGE}");
            ExitCode::from(2)
        }
    }
}
