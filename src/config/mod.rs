//! The service's one configuration: every SPEC *default* and every operational
//! setting, read from (lowest to highest precedence) built-in defaults, a TOML
//! file (`--config`), `LANDMARK_*` environment variables and command-line flags.
//!
//! Layers are merged as TOML trees before one strict deserialisation, so an
//! unknown key or a wrong type anywhere is an error that names its key and its
//! source. Environment names: `LANDMARK_<KEY>` for top-level keys (`LANDMARK_DB`),
//! `LANDMARK_<SECTION>_<KEY>` inside a section (`LANDMARK_PIPELINE_Z_THRESHOLD_M`);
//! any other `LANDMARK_*` variable is refused (with the nearest name), except
//! those other parts of the program read ([`OTHER_ENV`]).
//!
//! Three rooms: `schema` (the keys, their types and defaults), `layering`
//! (files, environment and flags merged into one tree) and `validation` (the
//! values checked and turned into the components' settings).

use std::path::PathBuf;

mod layering;
mod schema;
mod validation;

pub use layering::{Flag, Sources, OTHER_ENV};
pub use schema::{
    AuthConfig, Config, FusionConfig, LimitsConfig, LogConfig, LogFormat, OriginSearchConfig,
    PipelineConfig, RegistrySection, SearchConfig, SimilarityConfig, StereoConfig, TlsConfig,
    YawConfig,
};

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{origin}: {message}")]
    Invalid { origin: String, message: String },
}

fn invalid(origin: impl Into<String>, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        origin: origin.into(),
        message: message.into(),
    }
}
