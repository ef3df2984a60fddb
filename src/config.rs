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

use std::net::SocketAddr;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

use crate::api::conn::ConnectionLimits;
use crate::api::http::HttpConfig;
use crate::api::server::{ServerConfig, TlsFiles};
use crate::registry::RegistryConfig;
use crate::spatiogram::{
    BinModel, BuildParams, CovarianceFloor, FusionParams, KMeansParams, OriginSearchParams, Scheme,
    ScreenedParams, SimilarityParams, YawSearchParams,
};
use crate::vision::{
    CentreDepth, CentreStatistic, DecodeLimits, OriginMode, PipelineParams, RangePolicy, Recipe,
    SgmParams,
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

/// An enumerated setting by its name (the enum's one table of names).
fn named<T: std::str::FromStr<Err = crate::spatiogram::names::UnknownName>>(
    key: &str,
    value: &str,
) -> Result<T, ConfigError> {
    value
        .parse()
        .map_err(|e: crate::spatiogram::names::UnknownName| invalid(key, e.to_string()))
}

/// The effective configuration (`serve --print-config` prints it as TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Database: a SQLite file (created if missing), or a `postgres://` URL that
    /// several service processes may share.
    pub db: PathBuf,
    /// REST listen address.
    pub http: SocketAddr,
    /// gRPC listen address.
    pub grpc: SocketAddr,
    /// Where the Backup operation writes.
    pub backup_dir: PathBuf,
    /// Origins allowed by CORS (`*` for any); empty = no CORS headers. These (and
    /// the server's own pages) may also make state-changing requests from a browser.
    pub cors_origins: Vec<String>,
    /// Names the REST server answers to in `Host` (`*.suffix` for subdomains, `*`
    /// for any); IP addresses always work. Keeps pages on other names out (DNS
    /// rebinding). *Default* `localhost` and `*.localhost`.
    pub allowed_hosts: Vec<String>,
    pub log: LogConfig,
    pub auth: AuthConfig,
    pub tls: TlsConfig,
    pub limits: LimitsConfig,
    pub pipeline: PipelineConfig,
    pub stereo: StereoConfig,
    pub fusion: FusionConfig,
    pub similarity: SimilarityConfig,
    pub yaw: YawConfig,
    pub registry: RegistrySection,
    pub origin_search: OriginSearchConfig,
    pub search: SearchConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogConfig {
    /// `text` (human) or `json` (one object per line, for log shippers).
    pub format: LogFormat,
    /// tracing filter (`RUST_LOG` syntax); `RUST_LOG` itself wins when set.
    pub filter: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    Text,
    Json,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AuthConfig {
    /// Require an API key on every request even while no key exists and the
    /// server listens on loopback only.
    pub require_keys: bool,
    /// How often keys created or revoked by another process are picked up.
    pub reload_secs: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsConfig {
    /// PEM certificate chain; with `key`, both ports speak TLS only.
    pub cert: String,
    /// PEM private key (PKCS#8, PKCS#1 or SEC1).
    pub key: String,
    /// PEM CA: when set, clients must present a certificate it signed (mTLS).
    pub client_ca: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsConfig {
    /// Largest request (frames are uploads): *default* 32 MiB.
    pub max_request_bytes: usize,
    pub max_image_width: u32,
    pub max_image_height: u32,
    pub max_image_pixels: u64,
    /// Memory all frames processed at once may take (MiB; *default* 4096), each
    /// budgeted at 72 B per pixel plus its stereo cost volume: a frame that could
    /// never fit is refused (413), one that finds no room within 10 s gets 503.
    pub frame_memory_mib: u32,
    /// How long a query may wait and compute before it is stopped with 503 /
    /// DEADLINE_EXCEEDED (*default* 30 s; `exact` over a large registry is the
    /// query that needs it).
    pub query_deadline_secs: f64,
    /// REST connections: time to send a request's headers, time with no byte
    /// either way before a connection is closed, time a request (body included)
    /// may take, and open connections at most (*defaults* 10 s, 60 s, 300 s, 1024).
    pub http_header_timeout_secs: f64,
    pub http_idle_timeout_secs: f64,
    pub http_request_timeout_secs: f64,
    pub http_max_connections: usize,
    pub default_k: u32,
    pub max_k: u32,
    /// Incoming spatiograms may not have more components in any bin.
    pub max_components_per_bin: usize,
    pub default_page: u32,
    pub max_page: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    /// `recognition` (*default*: the recipe that recognises best) or `paper`
    /// (SPEC §3 as the paper has it). It sets the defaults of every other key of
    /// this section and of `registry.query_origin_search`; keys set explicitly
    /// still win.
    pub recipe: String,
    /// Binning scheme: `rgYn8` (*default*, relative luma) or another `rgY<N>` /
    /// `rgYn<N>` (the paper's: `rgY32`).
    pub scheme: String,
    /// Components per bin: 1 = single Gaussian, *default* m = 4.
    pub components: usize,
    /// Side of the centre patch in pixels (*default* 20).
    pub patch_px: u32,
    /// `median` (*default*) or `mean` of the centre patch depth.
    pub statistic: String,
    /// Depth slab half-width z_th in metres (*default* 1.0).
    pub z_threshold_m: f64,
    /// Slab anchor: `patch` (the centre patch, the paper, *default*) or
    /// `window_quantile` (the `centre_quantile` of the window's depths: survives
    /// windows whose centre falls between a landmark's parts).
    pub centre: String,
    pub centre_quantile: f64,
    /// Origin O: `front_surface` (the paper, *default*) or `axis` (an estimate of
    /// the landmark's vertical axis, so views from different sides share it).
    pub origin: String,
    /// For `axis`: footprint depth / width (1 for round or square landmarks).
    pub axis_depth_ratio: f64,
    /// Drop points within `ground_clearance_m` of the ground when a frame's camera
    /// height is known (its sensor's mount height or `params.camera_height_m`).
    pub ground_filter: bool,
    pub ground_clearance_m: f64,
    /// Covariance floor σ₀ in metres (*default* 0.05; the paper's 0.01).
    pub sigma0_m: f64,
    /// Bins with fewer points get the floor covariance.
    pub min_points: usize,
    /// k-means stopping threshold ε (*default* 0.001).
    pub kmeans_epsilon: f64,
    pub kmeans_max_iterations: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StereoConfig {
    /// `auto` (*default*: found per frame — a coarse pass over the window, then the
    /// window's range) or `fixed` (`[min_disparity, min_disparity +
    /// num_disparities)` for every frame). A frame's or its sensor's depth range
    /// wins over both.
    pub range: String,
    pub min_disparity: i32,
    pub num_disparities: u32,
    pub p1: u16,
    pub p2: u16,
    pub paths: u8,
    pub uniqueness_ratio: f32,
    pub lr_max_diff: f32,
    pub subpixel: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FusionConfig {
    /// `aspects` (*default*) or `cluster`.
    pub strategy: String,
    /// Register a landmark's aspects to each other before fusing (*default* on:
    /// their origins are single-view estimates; off in the paper's recipe).
    pub register_aspects: bool,
    pub max_components_per_bin: usize,
    pub cluster_components: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimilarityConfig {
    /// `colour_weighted` (ρ̂ · √B, B the colour histograms' agreement:
    /// *default*, the recognising recipe's), `normalized` (ρ̂, the paper
    /// recipe's) or `raw` (ρ).
    pub measure: String,
    /// `mean` (*default*) or `product` over channels.
    pub combine: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YawConfig {
    pub coarse_step_deg: f64,
    pub tolerance_deg: f64,
    pub min_separation_deg: f64,
    pub peaks_to_refine: usize,
    /// `chroma` (*default*: a match's yaw from the chromaticity channels, which
    /// the light's direction moves less than luma) or `all` (the paper's).
    pub cue: String,
    /// A match's yaw is reported ambiguous below this confidence (*default* 0.02).
    pub ambiguous_below: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegistrySection {
    /// `mode: auto` fuses into the best match at or above this similarity.
    pub auto_fuse_threshold: f64,
    /// Capacity of the live change feed.
    pub event_buffer: usize,
    /// Queries search their origin (±across × ±along, see [origin_search]) with
    /// the yaw by default (*default* false: the SPEC's yaw-only search).
    pub query_origin_search: bool,
    /// Memory for full descriptors loaded on demand by queries (MiB); the
    /// screens and stand-ins every query ranks by stay resident besides.
    pub descriptor_cache_mib: usize,
}

/// The largest depth a `search.*` key takes (a registry's candidates, say).
const MAX_SEARCH_DEPTH: usize = 1_000_000;

/// Depths of the screened top-k's stages (SPEC §8): deeper buys recall of the
/// exhaustive top-k for latency (BENCHMARKS.md, "Fleet scale"). Each stage takes
/// at least what the next needs (refine ≥ 2k, grid ≥ 2 · refine, shortlist ≥ grid).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchConfig {
    /// Candidates, best by the screen's bound, that the sweep may pick from.
    pub shortlist: usize,
    /// ... and at least this share of the candidates (large registries).
    pub shortlist_share: f64,
    /// Candidates given the grid stage (half by bound, half by the sweep).
    pub grid: usize,
    /// Candidates given the middle stage (the origin refinement on stand-ins);
    /// 0 skips it.
    pub levels: usize,
    /// Candidates given the full search, which scores.
    pub refine: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OriginSearchConfig {
    pub across_m: f64,
    pub along_m: f64,
    pub step_m: f64,
    pub refine_levels: u32,
}

impl Default for Config {
    /// The SPEC §9 and library defaults (the recognising recipe).
    fn default() -> Self {
        Config::for_recipe(Recipe::Recognition)
    }
}

impl Config {
    /// The defaults with `recipe`'s pipeline, read from the components themselves
    /// so that there is one source of truth for each number.
    pub fn for_recipe(recipe: Recipe) -> Self {
        let server = ServerConfig {
            registry: RegistryConfig::for_recipe(recipe),
            ..ServerConfig::default()
        };
        let r = &server.registry;
        let p = &r.pipeline;
        Self {
            db: server.db.clone(),
            http: server.http_addr,
            grpc: server.grpc_addr,
            backup_dir: r.backup_dir.clone(),
            cors_origins: server.http.cors_origins.clone(),
            allowed_hosts: server.http.allowed_hosts.clone(),
            log: LogConfig {
                format: LogFormat::Text,
                filter: "info".into(),
            },
            auth: AuthConfig {
                require_keys: server.require_keys,
                reload_secs: server.key_reload.as_secs(),
            },
            tls: TlsConfig {
                cert: String::new(),
                key: String::new(),
                client_ca: String::new(),
            },
            limits: LimitsConfig {
                max_request_bytes: server.http.max_request_bytes,
                max_image_width: r.decode.max_width,
                max_image_height: r.decode.max_height,
                max_image_pixels: r.decode.max_pixels,
                frame_memory_mib: r.frame_memory_mib,
                query_deadline_secs: r.query_deadline.as_secs_f64(),
                http_header_timeout_secs: server.connections.header_timeout.as_secs_f64(),
                http_idle_timeout_secs: server.connections.idle_timeout.as_secs_f64(),
                http_request_timeout_secs: server.connections.request_timeout.as_secs_f64(),
                http_max_connections: server.connections.max_connections,
                default_k: r.default_k,
                max_k: r.max_k,
                max_components_per_bin: r.max_components_per_bin,
                default_page: r.default_page,
                max_page: r.max_page,
            },
            pipeline: PipelineConfig {
                recipe: r.recipe.as_str().into(),
                scheme: p.build.scheme.name().to_string(),
                components: match p.build.model {
                    BinModel::Single => 1,
                    BinModel::Mixture { m } => m,
                },
                patch_px: p.patch_px,
                statistic: p.statistic.as_str().into(),
                z_threshold_m: p.z_threshold_m,
                centre: match p.centre {
                    CentreDepth::Patch => "patch".into(),
                    CentreDepth::WindowQuantile { .. } => "window_quantile".into(),
                },
                centre_quantile: match p.centre {
                    CentreDepth::WindowQuantile { q } => q,
                    CentreDepth::Patch => 0.05,
                },
                origin: match p.origin {
                    OriginMode::Axis { .. } => "axis".into(),
                    _ => "front_surface".into(),
                },
                axis_depth_ratio: match p.origin {
                    OriginMode::Axis { depth_ratio } => depth_ratio,
                    _ => 1.0,
                },
                ground_filter: r.ground_clearance_m.is_some(),
                ground_clearance_m: r
                    .ground_clearance_m
                    .or(Recipe::Recognition.ground_clearance_m())
                    .unwrap_or_default(),
                sigma0_m: p.build.floor.sigma0,
                min_points: p.build.floor.min_points,
                kmeans_epsilon: p.build.kmeans.epsilon,
                kmeans_max_iterations: p.build.kmeans.max_iterations,
            },
            stereo: StereoConfig {
                range: match r.stereo_range {
                    RangePolicy::Fixed => "fixed".into(),
                    _ => "auto".into(),
                },
                min_disparity: r.stereo.min_disparity,
                num_disparities: r.stereo.num_disparities,
                p1: r.stereo.p1,
                p2: r.stereo.p2,
                paths: r.stereo.paths,
                uniqueness_ratio: r.stereo.uniqueness_ratio,
                lr_max_diff: r.stereo.lr_max_diff,
                subpixel: r.stereo.subpixel,
            },
            fusion: FusionConfig {
                strategy: r.fusion.strategy.as_str().into(),
                register_aspects: r.fusion.registration.is_some(),
                max_components_per_bin: r.fusion.max_components_per_bin,
                cluster_components: r.fusion.cluster_components,
            },
            similarity: SimilarityConfig {
                measure: r.similarity.measure.as_str().into(),
                combine: r.similarity.combine.as_str().into(),
            },
            yaw: YawConfig {
                coarse_step_deg: r.yaw.coarse_step_deg,
                tolerance_deg: r.yaw.tolerance_deg,
                min_separation_deg: r.yaw.min_separation_deg,
                peaks_to_refine: r.yaw.peaks_to_refine,
                cue: r.yaw_cue.as_str().into(),
                ambiguous_below: r.yaw_ambiguous_below,
            },
            registry: RegistrySection {
                auto_fuse_threshold: r.auto_fuse_threshold,
                event_buffer: r.event_buffer,
                query_origin_search: r.query_origin_search,
                descriptor_cache_mib: r.descriptor_cache_bytes >> 20,
            },
            origin_search: OriginSearchConfig {
                across_m: r.origin_search.across_m,
                along_m: r.origin_search.along_m,
                step_m: r.origin_search.step_m,
                refine_levels: r.origin_search.refine_levels,
            },
            search: SearchConfig {
                shortlist: r.screened.shortlist,
                shortlist_share: r.screened.shortlist_share,
                grid: r.screened.grid,
                levels: r.screened.levels,
                refine: r.screened.refine,
            },
        }
    }
}

/// Where each layer comes from; flags are already mapped to config keys.
#[derive(Debug, Default, Clone)]
pub struct Sources {
    pub file: Option<PathBuf>,
    /// A config file's contents given directly (after `file`), e.g. one
    /// compiled into the binary; named `origin` in errors.
    pub text: Option<(String, String)>,
    pub env: Vec<(String, String)>,
    pub flags: Vec<Flag>,
}

/// One command-line setting of a config key, and the flag it came from (what an
/// error about it names).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Flag {
    pub key: String,
    pub value: String,
    pub origin: String,
}

impl Flag {
    /// `--set key=value`.
    pub fn set(key: impl Into<String>, value: impl Into<String>) -> Self {
        let key = key.into();
        Self {
            origin: format!("--set {key}"),
            key,
            value: value.into(),
        }
    }

    /// A flag of its own for one key, e.g. `--db` for `db`.
    pub fn named(flag: &str, key: impl Into<String>, value: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            value: value.into(),
            origin: flag.to_string(),
        }
    }
}

/// The `LANDMARK_*` variables that are not config keys, so `serve` lets them be:
/// the config file's own (`serve --config`), the client commands' (`--server`,
/// `--api-key`, `--ca`, `--client-cert`, `--client-key`; see `cli::ClientArgs`),
/// docker compose's published address and the tests' database switch.
pub const OTHER_ENV: &[&str] = &[
    "LANDMARK_CONFIG",
    "LANDMARK_SERVER",
    "LANDMARK_API_KEY",
    "LANDMARK_CA",
    "LANDMARK_CLIENT_CERT",
    "LANDMARK_CLIENT_KEY",
    "LANDMARK_PUBLISH_ADDR",
    // the tests' and the benchmarks' PostgreSQL switches, inherited by the
    // servers they start
    "LANDMARK_TEST_POSTGRES",
    "LANDMARK_BENCH_POSTGRES",
];

impl Sources {
    /// The `LANDMARK_*` variables of this process.
    pub fn process_env() -> Vec<(String, String)> {
        std::env::vars()
            .filter(|(k, _)| k.starts_with("LANDMARK_"))
            .collect()
    }
}

/// Which layer set each key (dotted path → file path, variable name or flag), so
/// an error about a key can say where its value came from.
#[derive(Debug, Default)]
struct Origins(std::collections::BTreeMap<String, String>);

impl Origins {
    /// `key (from source)` for a key a layer set; for one the defaults hold, the
    /// keys of its section that layers did set (a check across keys, e.g.
    /// `default_k <= max_k`, is about them).
    fn label(&self, key: &str) -> String {
        if let Some(origin) = self.0.get(key) {
            return format!("{key} (from {origin})");
        }
        let section = key.split('.').next().unwrap_or(key);
        let set: Vec<String> = self
            .0
            .iter()
            .filter(|(k, _)| k.split('.').next() == Some(section))
            .map(|(k, o)| format!("{k} from {o}"))
            .collect();
        if set.is_empty() {
            format!("{key} (default)")
        } else {
            format!("{key} ({})", set.join(", "))
        }
    }

    /// The error `e` (whose origin is a key) with that key's source.
    fn name_source(&self, e: ConfigError) -> ConfigError {
        match e {
            ConfigError::Invalid { origin, message } => ConfigError::Invalid {
                origin: self.label(&origin),
                message,
            },
            other => other,
        }
    }
}

/// Every config key as a dotted path (`pipeline.z_threshold_m`).
fn keys(defaults: &Table) -> Vec<String> {
    let mut out = Vec::new();
    for (key, value) in defaults {
        match value.as_table() {
            Some(section) => out.extend(section.keys().map(|k| format!("{key}.{k}"))),
            None => out.push(key.clone()),
        }
    }
    out
}

/// A config key's environment variable: `pipeline.z_threshold_m` →
/// `LANDMARK_PIPELINE_Z_THRESHOLD_M`.
fn env_name(key: &str) -> String {
    format!("LANDMARK_{}", key.replace('.', "_").to_ascii_uppercase())
}

/// Levenshtein distance (by characters).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (above + 1)
                .min(row[j] + 1)
                .min(diagonal + usize::from(ca != cb));
            diagonal = above;
        }
    }
    row[b.len()]
}

/// `; did you mean X?` for the nearest of `candidates` within a few edits.
fn did_you_mean<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    let limit = (name.chars().count() / 5).clamp(2, 4);
    candidates
        .into_iter()
        .map(|c| (edit_distance(name, c), c))
        .filter(|&(d, _)| d <= limit)
        .min()
        .map(|(_, c)| format!("; did you mean {c}?"))
        .unwrap_or_default()
}

/// The error for a key the config does not have.
fn unknown_key(path: &str, origin: &str, defaults: &Table) -> ConfigError {
    let known = keys(defaults);
    invalid(
        format!("{path} (from {origin})"),
        format!(
            "unknown config key{}",
            did_you_mean(path, known.iter().map(String::as_str))
        ),
    )
}

impl Config {
    /// Merge defaults < file < environment < flags, then validate. The defaults
    /// are those of the recipe the layers ask for (`pipeline.recipe`). Every error
    /// names the key and where its value came from.
    pub fn load(sources: &Sources) -> Result<Config, ConfigError> {
        let recipe = requested_recipe(sources)?;
        let Value::Table(mut tree) = Value::try_from(Config::for_recipe(recipe))
            .map_err(|e| invalid("defaults", e.to_string()))?
        else {
            return Err(invalid("defaults", "not a table"));
        };
        let defaults = tree.clone();
        let mut origins = Origins::default();
        if let Some(path) = &sources.file {
            let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
                path: path.clone(),
                source,
            })?;
            let origin = path.display().to_string();
            let file: Table = toml::from_str(&text).map_err(|e| invalid(&origin, e.to_string()))?;
            merge(&mut tree, &defaults, file, "", &origin, &mut origins)?;
        }
        if let Some((origin, text)) = &sources.text {
            let layer: Table = toml::from_str(text).map_err(|e| invalid(origin, e.to_string()))?;
            merge(&mut tree, &defaults, layer, "", origin, &mut origins)?;
        }
        for (name, value) in &sources.env {
            if OTHER_ENV.contains(&name.as_str()) || !name.starts_with("LANDMARK_") {
                continue;
            }
            let Some(path) = env_key(&defaults, name) else {
                let known: Vec<String> = keys(&defaults).iter().map(|k| env_name(k)).collect();
                let candidates = known
                    .iter()
                    .map(String::as_str)
                    .chain(OTHER_ENV.iter().copied());
                return Err(invalid(
                    format!("{name} (environment)"),
                    format!(
                        "not a config variable (LANDMARK_<SECTION>_<KEY>, see `serve --print-config`){}",
                        did_you_mean(name, candidates)
                    ),
                ));
            };
            set(&mut tree, &defaults, &path, value, name, &mut origins)?;
        }
        for flag in &sources.flags {
            let path: Vec<String> = flag.key.split('.').map(str::to_string).collect();
            set(
                &mut tree,
                &defaults,
                &path,
                &flag.value,
                &flag.origin,
                &mut origins,
            )?;
        }
        let config: Config = serde_path_to_error::deserialize(Value::Table(tree)).map_err(
            |e: serde_path_to_error::Error<toml::de::Error>| {
                let key = e.path().to_string();
                // `cors_origins[1]` was set as `cors_origins`
                let key = key.split('[').next().unwrap_or(&key).to_string();
                invalid(origins.label(&key), e.inner().message().to_string())
            },
        )?;
        config.server_config().map_err(|e| origins.name_source(e))?;
        Ok(config)
    }

    /// The effective values as TOML (what `serve --print-config` shows).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print: {e}\n"))
    }

    /// The settings of the components, validated.
    pub fn server_config(&self) -> Result<ServerConfig, ConfigError> {
        let defaults = ServerConfig::default();
        let p = &self.pipeline;
        let scheme =
            Scheme::parse(&p.scheme).map_err(|e| invalid("pipeline.scheme", e.to_string()))?;
        let model = match p.components {
            0 => return Err(invalid("pipeline.components", "must be at least 1")),
            1 => BinModel::Single,
            m => BinModel::Mixture { m },
        };
        let recipe: Recipe = named("pipeline.recipe", &p.recipe)?;
        let statistic: CentreStatistic = named("pipeline.statistic", &p.statistic)?;
        let centre = match p.centre.as_str() {
            "patch" => CentreDepth::Patch,
            "window_quantile" => CentreDepth::WindowQuantile {
                q: p.centre_quantile,
            },
            other => {
                return Err(invalid(
                    "pipeline.centre",
                    format!("`{other}`: expected patch or window_quantile"),
                ))
            }
        };
        let origin = match p.origin.as_str() {
            "front_surface" => OriginMode::FrontSurface,
            "axis" => OriginMode::Axis {
                depth_ratio: p.axis_depth_ratio,
            },
            other => {
                return Err(invalid(
                    "pipeline.origin",
                    format!("`{other}`: expected front_surface or axis"),
                ))
            }
        };
        let pipeline = PipelineParams {
            patch_px: p.patch_px,
            statistic,
            centre,
            origin,
            z_threshold_m: p.z_threshold_m,
            build: BuildParams {
                scheme,
                model,
                kmeans: KMeansParams {
                    epsilon: p.kmeans_epsilon,
                    max_iterations: p.kmeans_max_iterations,
                    ..KMeansParams::default()
                },
                floor: CovarianceFloor {
                    sigma0: p.sigma0_m,
                    min_points: p.min_points,
                },
            },
            ..defaults.registry.pipeline.clone()
        };
        pipeline
            .validate()
            .map_err(|e| invalid("pipeline", e.to_string()))?;
        let ground_clearance_m = if p.ground_filter {
            if !(p.ground_clearance_m.is_finite() && (0.0..=2.0).contains(&p.ground_clearance_m)) {
                return Err(invalid(
                    "pipeline.ground_clearance_m",
                    "must be a number of metres in [0, 2]",
                ));
            }
            Some(p.ground_clearance_m)
        } else {
            None
        };
        let s = &self.stereo;
        let stereo_range = match s.range.as_str() {
            "auto" => RangePolicy::Auto,
            "fixed" => RangePolicy::Fixed,
            other => {
                return Err(invalid(
                    "stereo.range",
                    format!("must be \"auto\" or \"fixed\", got {other:?}"),
                ))
            }
        };
        let stereo = SgmParams {
            min_disparity: s.min_disparity,
            num_disparities: s.num_disparities,
            p1: s.p1,
            p2: s.p2,
            paths: s.paths,
            uniqueness_ratio: s.uniqueness_ratio,
            lr_max_diff: s.lr_max_diff,
            subpixel: s.subpixel,
            ..defaults.registry.stereo.clone()
        };
        stereo
            .validate()
            .map_err(|e| invalid("stereo", e.to_string()))?;
        let fusion = FusionParams {
            strategy: named("fusion.strategy", &self.fusion.strategy)?,
            max_components_per_bin: self.fusion.max_components_per_bin,
            cluster_components: self.fusion.cluster_components,
            registration: self
                .fusion
                .register_aspects
                .then(crate::spatiogram::RegistrationParams::default),
            ..defaults.registry.fusion
        };
        fusion
            .validate()
            .map_err(|e| invalid("fusion", e.to_string()))?;
        let similarity = SimilarityParams {
            measure: named("similarity.measure", &self.similarity.measure)?,
            combine: named("similarity.combine", &self.similarity.combine)?,
        };
        let yaw = YawSearchParams {
            coarse_step_deg: self.yaw.coarse_step_deg,
            tolerance_deg: self.yaw.tolerance_deg,
            min_separation_deg: self.yaw.min_separation_deg,
            peaks_to_refine: self.yaw.peaks_to_refine,
        };
        yaw.validate().map_err(|e| invalid("yaw", e.to_string()))?;
        let yaw_cue = named("yaw.cue", &self.yaw.cue)?;
        let yaw_ambiguous_below = self.yaw.ambiguous_below;
        if !(yaw_ambiguous_below.is_finite() && (0.0..1.0).contains(&yaw_ambiguous_below)) {
            return Err(invalid("yaw.ambiguous_below", "must be in [0, 1)"));
        }
        let l = &self.limits;
        if l.max_k == 0 || l.default_k == 0 || l.default_k > l.max_k {
            return Err(invalid("limits.default_k", "need 1 <= default_k <= max_k"));
        }
        if l.max_page == 0 || l.default_page == 0 || l.default_page > l.max_page {
            return Err(invalid(
                "limits.default_page",
                "need 1 <= default_page <= max_page",
            ));
        }
        if l.max_request_bytes < 1024 {
            return Err(invalid("limits.max_request_bytes", "must be at least 1024"));
        }
        let threshold = self.registry.auto_fuse_threshold;
        if !(threshold.is_finite() && (0.0..=1.0).contains(&threshold)) {
            return Err(invalid("registry.auto_fuse_threshold", "must be in [0, 1]"));
        }
        let origin_search = OriginSearchParams {
            across_m: self.origin_search.across_m,
            along_m: self.origin_search.along_m,
            step_m: self.origin_search.step_m,
            refine_levels: self.origin_search.refine_levels,
            ..OriginSearchParams::default()
        };
        origin_search
            .validate()
            .map_err(|e| invalid("origin_search", e.to_string()))?;
        for (key, v) in [
            (
                "limits.http_header_timeout_secs",
                l.http_header_timeout_secs,
            ),
            ("limits.http_idle_timeout_secs", l.http_idle_timeout_secs),
            (
                "limits.http_request_timeout_secs",
                l.http_request_timeout_secs,
            ),
            ("limits.query_deadline_secs", l.query_deadline_secs),
        ] {
            if !(v.is_finite() && (0.1..=86_400.0).contains(&v)) {
                return Err(invalid(key, "must be a number of seconds in [0.1, 86400]"));
            }
        }
        if l.http_max_connections == 0 {
            return Err(invalid("limits.http_max_connections", "must be at least 1"));
        }
        if self.limits.frame_memory_mib == 0 {
            return Err(invalid("limits.frame_memory_mib", "must be at least 1"));
        }
        if self.registry.descriptor_cache_mib > 1 << 20 {
            return Err(invalid(
                "registry.descriptor_cache_mib",
                "must be at most 1048576 (1 TiB)",
            ));
        }
        if self.registry.event_buffer == 0 {
            return Err(invalid("registry.event_buffer", "must be at least 1"));
        }
        let d = &self.search;
        for (key, v, least) in [
            ("search.shortlist", d.shortlist, 1),
            ("search.grid", d.grid, 1),
            ("search.levels", d.levels, 0),
            ("search.refine", d.refine, 1),
        ] {
            if !(least..=MAX_SEARCH_DEPTH).contains(&v) {
                return Err(invalid(
                    key,
                    format!("must be a whole number in [{least}, {MAX_SEARCH_DEPTH}]"),
                ));
            }
        }
        if !(d.shortlist_share.is_finite() && (0.0..=1.0).contains(&d.shortlist_share)) {
            return Err(invalid(
                "search.shortlist_share",
                "must be a number in [0, 1]",
            ));
        }
        let tls = match (self.tls.cert.is_empty(), self.tls.key.is_empty()) {
            (true, true) => {
                if !self.tls.client_ca.is_empty() {
                    return Err(invalid(
                        "tls.client_ca",
                        "client certificates need TLS: set tls.cert and tls.key",
                    ));
                }
                None
            }
            (false, false) => Some(TlsFiles {
                cert: self.tls.cert.clone().into(),
                key: self.tls.key.clone().into(),
                client_ca: (!self.tls.client_ca.is_empty())
                    .then(|| self.tls.client_ca.clone().into()),
            }),
            (true, false) => return Err(invalid("tls.cert", "tls.key is set but tls.cert is not")),
            (false, true) => return Err(invalid("tls.key", "tls.cert is set but tls.key is not")),
        };
        if self.auth.reload_secs == 0 {
            return Err(invalid("auth.reload_secs", "must be at least 1"));
        }
        Ok(ServerConfig {
            db: self.db.clone(),
            http_addr: self.http,
            grpc_addr: self.grpc,
            registry: RegistryConfig {
                recipe,
                pipeline,
                ground_clearance_m,
                stereo,
                stereo_range,
                decode: DecodeLimits {
                    max_width: l.max_image_width,
                    max_height: l.max_image_height,
                    max_pixels: l.max_image_pixels,
                },
                fusion,
                similarity,
                yaw,
                yaw_cue,
                yaw_ambiguous_below,
                auto_fuse_threshold: threshold,
                default_k: l.default_k,
                max_k: l.max_k,
                max_components_per_bin: l.max_components_per_bin,
                default_page: l.default_page,
                max_page: l.max_page,
                backup_dir: self.backup_dir.clone(),
                event_buffer: self.registry.event_buffer,
                frame_memory_mib: l.frame_memory_mib,
                query_deadline: std::time::Duration::from_secs_f64(l.query_deadline_secs),
                descriptor_cache_bytes: self.registry.descriptor_cache_mib << 20,
                query_origin_search: self.registry.query_origin_search,
                origin_search,
                screened: ScreenedParams {
                    shortlist: d.shortlist,
                    shortlist_share: d.shortlist_share,
                    grid: d.grid,
                    levels: d.levels,
                    refine: d.refine,
                    ..ScreenedParams::default()
                },
            },
            http: HttpConfig {
                max_request_bytes: l.max_request_bytes,
                cors_origins: self.cors_origins.clone(),
                allowed_hosts: self.allowed_hosts.clone(),
            },
            connections: ConnectionLimits {
                header_timeout: secs(l.http_header_timeout_secs),
                idle_timeout: secs(l.http_idle_timeout_secs),
                request_timeout: secs(l.http_request_timeout_secs),
                max_connections: l.http_max_connections,
            },
            tls,
            require_keys: self.auth.require_keys,
            key_reload: std::time::Duration::from_secs(self.auth.reload_secs),
        })
    }
}

/// The recipe the layers ask for (the last layer naming `pipeline.recipe` wins),
/// read before the merge because it decides the defaults the layers apply to.
fn requested_recipe(sources: &Sources) -> Result<Recipe, ConfigError> {
    let mut requested: Option<(String, String)> = None;
    let from_toml = |text: &str, origin: &str| -> Result<Option<(String, String)>, ConfigError> {
        let table: Table = toml::from_str(text).map_err(|e| invalid(origin, e.to_string()))?;
        Ok(table
            .get("pipeline")
            .and_then(|p| p.get("recipe"))
            .and_then(Value::as_str)
            .map(|r| (r.to_string(), origin.to_string())))
    };
    if let Some(path) = &sources.file {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.clone(),
            source,
        })?;
        requested = from_toml(&text, &path.display().to_string())?.or(requested);
    }
    if let Some((origin, text)) = &sources.text {
        requested = from_toml(text, origin)?.or(requested);
    }
    for (name, value) in &sources.env {
        if name == "LANDMARK_PIPELINE_RECIPE" {
            requested = Some((value.clone(), name.clone()));
        }
    }
    for flag in &sources.flags {
        if flag.key == "pipeline.recipe" {
            requested = Some((flag.value.clone(), flag.origin.clone()));
        }
    }
    match requested {
        None => Ok(Recipe::default()),
        Some((name, origin)) => name
            .parse()
            .map_err(|e: crate::spatiogram::names::UnknownName| {
                invalid(format!("pipeline.recipe (from {origin})"), e.to_string())
            }),
    }
}

/// `LANDMARK_PIPELINE_Z_THRESHOLD_M` → `["pipeline", "z_threshold_m"]`, when that
/// key exists; top-level keys first, then `<section>_<key>`.
fn env_key(defaults: &Table, name: &str) -> Option<Vec<String>> {
    let rest = name.strip_prefix("LANDMARK_")?.to_ascii_lowercase();
    if defaults.get(&rest).is_some_and(|v| !v.is_table()) {
        return Some(vec![rest]);
    }
    defaults.iter().find_map(|(section, value)| {
        let table = value.as_table()?;
        let key = rest.strip_prefix(section.as_str())?.strip_prefix('_')?;
        table
            .contains_key(key)
            .then(|| vec![section.clone(), key.to_string()])
    })
}

/// Set one key from a string, typed like its default (so `db=123` stays a
/// string); a value that is not TOML is taken as a string, so that a wrong type
/// is reported like one from a file (`invalid type: string "far", expected f64`).
fn set(
    tree: &mut Table,
    defaults: &Table,
    path: &[String],
    raw: &str,
    origin: &str,
    origins: &mut Origins,
) -> Result<(), ConfigError> {
    let dotted = path.join(".");
    let unknown = || unknown_key(&dotted, origin, defaults);
    let (last, parents) = path.split_last().ok_or_else(unknown)?;
    let mut default_table = defaults;
    let mut table = tree;
    for p in parents {
        default_table = default_table
            .get(p)
            .and_then(Value::as_table)
            .ok_or_else(unknown)?;
        table = table
            .get_mut(p)
            .and_then(Value::as_table_mut)
            .ok_or_else(unknown)?;
    }
    let default = default_table.get(last).ok_or_else(unknown)?;
    let value = match default {
        Value::Table(_) => {
            return Err(invalid(
                format!("{dotted} (from {origin})"),
                "is a section: set one of its keys (`serve --print-config` lists them)",
            ))
        }
        Value::String(_) => Value::String(raw.to_string()),
        Value::Array(_) if !raw.trim_start().starts_with('[') => Value::Array(
            raw.split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(|s| Value::String(s.to_string()))
                .collect(),
        ),
        _ => toml::from_str::<Table>(&format!("v = {raw}"))
            .ok()
            .and_then(|mut doc| doc.remove("v"))
            .unwrap_or_else(|| Value::String(raw.to_string())),
    };
    table.insert(last.clone(), value);
    origins.0.insert(dotted, origin.to_string());
    Ok(())
}

/// Deep-merge `overlay` into `base`, refusing keys the defaults do not have;
/// `prefix` is the dotted path of `base` (empty at the top).
fn merge(
    base: &mut Table,
    defaults: &Table,
    overlay: Table,
    prefix: &str,
    origin: &str,
    origins: &mut Origins,
) -> Result<(), ConfigError> {
    for (key, value) in overlay {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match (base.get_mut(&key), value) {
            (Some(Value::Table(b)), Value::Table(o)) => {
                merge(b, defaults, o, &path, origin, origins)?
            }
            (Some(slot), value) => {
                *slot = value;
                origins.0.insert(path, origin.to_string());
            }
            (None, _) => return Err(unknown_key(&path, origin, defaults)),
        }
    }
    Ok(())
}

fn secs(v: f64) -> std::time::Duration {
    std::time::Duration::from_secs_f64(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(text: &str) -> tempfile::NamedTempFile {
        use std::io::Write;
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(text.as_bytes()).unwrap();
        f
    }

    #[test]
    fn defaults_are_the_spec_defaults() {
        let c = Config::load(&Sources::default()).unwrap();
        assert_eq!(c, Config::default());
        assert_eq!(c.db, PathBuf::from("landmarks.db"));
        assert_eq!(c.http.to_string(), "127.0.0.1:8080");
        assert_eq!(c.grpc.to_string(), "127.0.0.1:50051");
        // SPEC §3: the defaults are the recognising recipe.
        assert_eq!(c.pipeline.recipe, "recognition");
        assert_eq!(c.similarity.measure, "colour_weighted");
        assert_eq!(c.pipeline.scheme, "rgYn8");
        assert_eq!(c.pipeline.centre, "window_quantile");
        assert_eq!(c.pipeline.origin, "axis");
        assert_eq!(c.pipeline.sigma0_m, 0.05);
        assert!(c.pipeline.ground_filter);
        assert!(c.registry.query_origin_search);
        assert!(c.fusion.register_aspects);
        assert_eq!(c.yaw.cue, "chroma");
        assert_eq!(c.stereo.range, "auto");
        assert_eq!(c.pipeline.components, 4);
        assert_eq!(c.pipeline.patch_px, 20);
        assert_eq!(c.pipeline.z_threshold_m, 1.0);
        assert_eq!(c.pipeline.kmeans_epsilon, 0.001);
        assert_eq!(c.limits.max_request_bytes, 32 * 1024 * 1024);
        assert_eq!(c.server_config().unwrap(), ServerConfig::default());
    }

    #[test]
    fn the_search_depths_are_configurable_and_checked() {
        let c = Config::load(&Sources {
            env: vec![("LANDMARK_SEARCH_REFINE".into(), "40".into())],
            flags: vec![Flag::set("search.levels", "0")],
            ..Sources::default()
        })
        .unwrap();
        let s = c.server_config().unwrap().registry.screened;
        let defaults = ScreenedParams::default();
        assert_eq!(
            (s.shortlist, s.grid, s.levels, s.refine),
            (defaults.shortlist, defaults.grid, 0, 40)
        );
        let refused = Config::load(&Sources {
            flags: vec![Flag::set("search.refine", "0")],
            ..Sources::default()
        })
        .unwrap_err()
        .to_string();
        assert!(refused.contains("search.refine"), "{refused}");
        assert_eq!(s.shortlist_share, 0.01);
        let share = |v: &str| {
            Config::load(&Sources {
                flags: vec![Flag::set("search.shortlist_share", v)],
                ..Sources::default()
            })
            .and_then(|c| c.server_config())
        };
        assert_eq!(
            share("0.05").unwrap().registry.screened.shortlist_share,
            0.05
        );
        let refused = share("1.5").unwrap_err().to_string();
        assert!(refused.contains("search.shortlist_share"), "{refused}");
    }

    #[test]
    fn the_paper_recipe_is_one_key_away() {
        for sources in [
            Sources {
                flags: vec![Flag::set("pipeline.recipe", "paper")],
                ..Sources::default()
            },
            Sources {
                env: vec![("LANDMARK_PIPELINE_RECIPE".into(), "paper".into())],
                ..Sources::default()
            },
            Sources {
                text: Some(("inline".into(), "[pipeline]\nrecipe = \"paper\"\n".into())),
                ..Sources::default()
            },
        ] {
            let c = Config::load(&sources).unwrap();
            let p = &c.pipeline;
            assert_eq!(
                (p.scheme.as_str(), p.centre.as_str(), p.origin.as_str()),
                ("rgY32", "patch", "front_surface")
            );
            assert_eq!(p.sigma0_m, 0.01);
            assert!(!p.ground_filter);
            assert!(!c.registry.query_origin_search);
            assert!(!c.fusion.register_aspects);
            assert_eq!(c.yaw.cue, "all");
            assert_eq!(c.similarity.measure, "normalized");
            let r = c.server_config().unwrap().registry;
            assert_eq!(r.pipeline, crate::vision::Recipe::Paper.pipeline());
            assert_eq!(r.recipe, crate::vision::Recipe::Paper);
        }
        // Keys set explicitly still win over the preset.
        let c = Config::load(&Sources {
            flags: vec![
                Flag::set("pipeline.recipe", "paper"),
                Flag::set("pipeline.scheme", "rgYn16"),
            ],
            ..Sources::default()
        })
        .unwrap();
        assert_eq!(c.pipeline.scheme, "rgYn16");
        assert_eq!(c.pipeline.centre, "patch");
        let bad = Config::load(&Sources {
            flags: vec![Flag::set("pipeline.recipe", "fancy")],
            ..Sources::default()
        })
        .unwrap_err();
        assert!(bad.to_string().contains("pipeline.recipe"), "{bad}");
    }

    #[test]
    fn flags_beat_environment_beat_file_beat_defaults() {
        let file = write(
            "db = \"file.db\"\nhttp = \"127.0.0.1:1111\"\ngrpc = \"127.0.0.1:2222\"\n\
             [pipeline]\nz_threshold_m = 0.5\npatch_px = 10\n",
        );
        let sources = Sources {
            file: Some(file.path().to_path_buf()),
            env: vec![
                ("LANDMARK_DB".into(), "env.db".into()),
                ("LANDMARK_HTTP".into(), "127.0.0.1:3333".into()),
                ("LANDMARK_PIPELINE_Z_THRESHOLD_M".into(), "0.7".into()),
                ("LANDMARK_API_KEY".into(), "not a config key".into()),
            ],
            flags: vec![Flag::set("db", "flag.db")],
            ..Sources::default()
        };
        let c = Config::load(&sources).unwrap();
        assert_eq!(c.db, PathBuf::from("flag.db"), "flag wins");
        assert_eq!(c.http.to_string(), "127.0.0.1:3333", "env beats file");
        assert_eq!(c.grpc.to_string(), "127.0.0.1:2222", "file beats default");
        assert_eq!(c.pipeline.z_threshold_m, 0.7);
        assert_eq!(c.pipeline.patch_px, 10);
        assert_eq!(c.pipeline.components, 4, "untouched keys keep defaults");
        let server = c.server_config().unwrap();
        assert_eq!(server.registry.pipeline.z_threshold_m, 0.7);
        assert_eq!(server.registry.pipeline.patch_px, 10);
    }

    #[test]
    fn errors_name_the_key_and_where_it_came_from() {
        let file = write("[pipeline]\nz_threshold = 0.5\n");
        let e = Config::load(&Sources {
            file: Some(file.path().to_path_buf()),
            ..Sources::default()
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("z_threshold"), "{e}");
        let e = Config::load(&Sources {
            env: vec![("LANDMARK_LIMITS_MAX_K".into(), "lots".into())],
            ..Sources::default()
        })
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("LANDMARK_LIMITS_MAX_K") && e.contains("limits.max_k"),
            "{e}"
        );
        let e = Config::load(&Sources {
            flags: vec![Flag::set("fusion.strategy", "average")],
            ..Sources::default()
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("fusion.strategy"), "{e}");
        let e = Config::load(&Sources {
            flags: vec![Flag::set("tls.cert", "/x.pem")],
            ..Sources::default()
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("tls.key"), "{e}");
    }

    fn env_error(name: &str, value: &str) -> String {
        Config::load(&Sources {
            env: vec![(name.into(), value.into())],
            ..Sources::default()
        })
        .unwrap_err()
        .to_string()
    }

    fn flag_error(flag: Flag) -> String {
        Config::load(&Sources {
            flags: vec![flag],
            ..Sources::default()
        })
        .unwrap_err()
        .to_string()
    }

    /// The error of loading a file holding `text`, its path written FILE.
    fn file_error(text: &str) -> String {
        let file = write(text);
        let e = Config::load(&Sources {
            file: Some(file.path().to_path_buf()),
            ..Sources::default()
        })
        .unwrap_err()
        .to_string();
        e.replace(&file.path().display().to_string(), "FILE")
    }

    #[test]
    fn unknown_variables_are_refused_with_the_nearest_name() {
        assert_eq!(
            env_error("LANDMARK_PIPELINE_Z_TRESHOLD_M", "0.8"),
            "LANDMARK_PIPELINE_Z_TRESHOLD_M (environment): not a config variable \
             (LANDMARK_<SECTION>_<KEY>, see `serve --print-config`); did you mean \
             LANDMARK_PIPELINE_Z_THRESHOLD_M?"
        );
        let far = env_error("LANDMARK_WHATEVER", "1");
        assert!(far.starts_with("LANDMARK_WHATEVER (environment): not a config variable"));
        assert!(!far.contains("did you mean"), "nothing is near: {far}");
        assert!(env_error("LANDMARK_API_KY", "k").ends_with("did you mean LANDMARK_API_KEY?"));
    }

    /// The variables the CLI and the packaging read are not config keys, and are
    /// not refused: every `env` of the client commands' flags is in OTHER_ENV.
    #[test]
    fn variables_read_elsewhere_are_left_alone() {
        use clap::Args;
        let client = crate::cli::ClientArgs::augment_args(clap::Command::new("client"));
        let names: Vec<String> = client
            .get_arguments()
            .filter_map(|a| a.get_env())
            .map(|e| e.to_string_lossy().into_owned())
            .collect();
        assert!(names.contains(&"LANDMARK_API_KEY".to_string()), "{names:?}");
        for name in &names {
            assert!(OTHER_ENV.contains(&name.as_str()), "{name}");
        }
        let env = OTHER_ENV
            .iter()
            .map(|n| (n.to_string(), "x".to_string()))
            .chain([("LANDMARK_PIPELINE_Z_THRESHOLD_M".into(), "0.8".into())])
            .collect();
        let c = Config::load(&Sources {
            env,
            ..Sources::default()
        })
        .unwrap();
        assert_eq!(c.pipeline.z_threshold_m, 0.8);
    }

    #[test]
    fn wrong_types_name_the_key_and_its_source() {
        assert_eq!(
            env_error("LANDMARK_PIPELINE_Z_THRESHOLD_M", "far"),
            "pipeline.z_threshold_m (from LANDMARK_PIPELINE_Z_THRESHOLD_M): invalid type: \
             string \"far\", expected f64"
        );
        assert_eq!(
            flag_error(Flag::set("limits.max_k", "-1")),
            "limits.max_k (from --set limits.max_k): invalid value: integer `-1`, expected u32"
        );
        assert_eq!(
            flag_error(Flag::named("--http", "http", "not-an-address")),
            "http (from --http): invalid socket address syntax"
        );
        assert_eq!(
            file_error("[pipeline]\nz_threshold_m = \"far\"\n"),
            "pipeline.z_threshold_m (from FILE): invalid type: string \"far\", expected f64"
        );
    }

    #[test]
    fn set_errors_name_the_key_they_set() {
        assert_eq!(
            flag_error(Flag::set("pipeline.z_treshold_m", "0.8")),
            "pipeline.z_treshold_m (from --set pipeline.z_treshold_m): unknown config key; \
             did you mean pipeline.z_threshold_m?"
        );
        assert_eq!(
            flag_error(Flag::set("pipeline", "1")),
            "pipeline (from --set pipeline): is a section: set one of its keys \
             (`serve --print-config` lists them)"
        );
        // a check of the value names the key and the flag that set it
        assert_eq!(
            flag_error(Flag::set("registry.auto_fuse_threshold", "2")),
            "registry.auto_fuse_threshold (from --set registry.auto_fuse_threshold): \
             must be in [0, 1]"
        );
        // a check across keys names the ones set
        assert_eq!(
            flag_error(Flag::set("limits.max_k", "3")),
            "limits.default_k (limits.max_k from --set limits.max_k): need 1 <= default_k <= max_k"
        );
        assert_eq!(
            file_error("[pipeline]\nz_treshold_m = 0.5\n"),
            "pipeline.z_treshold_m (from FILE): unknown config key; did you mean \
             pipeline.z_threshold_m?"
        );
    }

    #[test]
    fn edit_distances() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("same", "same"), 0);
        assert_eq!(edit_distance("TRESHOLD", "THRESHOLD"), 1);
    }

    #[test]
    fn the_shipped_tuned_config_loads() {
        let text = include_str!("../docker/landmark-registry.toml");
        let c = Config::load(&Sources {
            text: Some(("tuned".into(), text.into())),
            ..Sources::default()
        })
        .unwrap();
        assert_eq!(c.pipeline.scheme, "rgYn8");
        assert!(c.registry.query_origin_search);
        let server = c.server_config().unwrap();
        assert_eq!(
            server.registry.pipeline.origin,
            crate::vision::OriginMode::Axis { depth_ratio: 1.0 }
        );
    }

    #[test]
    fn printed_config_loads_back_to_the_same_values() {
        let c = Config::load(&Sources {
            flags: vec![
                Flag::set("pipeline.components", "1"),
                Flag::set("cors_origins", "http://a.example,http://b.example"),
            ],
            ..Sources::default()
        })
        .unwrap();
        assert_eq!(c.cors_origins.len(), 2);
        let file = write(&c.to_toml());
        let back = Config::load(&Sources {
            file: Some(file.path().to_path_buf()),
            ..Sources::default()
        })
        .unwrap();
        assert_eq!(back, c);
        assert_eq!(
            back.server_config().unwrap().registry.pipeline.build.model,
            BinModel::Single
        );
    }
}
