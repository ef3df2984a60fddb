//! The configuration's keys: one struct per section with its types, docs and
//! defaults, the defaults read from the components themselves (one source of
//! truth for each number), and printing as TOML.

use std::net::SocketAddr;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::api::server::ServerConfig;
use crate::registry::RegistryConfig;
use crate::spatiogram::BinModel;
use crate::vision::{CentreDepth, OriginMode, RangePolicy, Recipe};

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
    /// `mode: auto` joins a view to its best match only at or above this
    /// similarity (the ranking measure's units; calibrated in BENCHMARKS.md,
    /// "Fusion over a fleet's life") …
    pub auto_join_threshold: f64,
    /// … or this one when the frame and the match both have map positions,
    /// no farther apart than `auto_join_max_distance_m`.
    pub auto_join_threshold_near: f64,
    /// … and only when the best beats the runner-up by this much.
    pub auto_join_margin: f64,
    /// Landmarks farther than this from a frame's map position (metres) are
    /// not candidates for it, however alike they look.
    pub auto_join_max_distance_m: f64,
    /// An aspect whose estimated yaw has a lower confidence (the flip of a
    /// symmetric landmark) is held out of the fused entry until it can tell.
    pub hold_yaw_below: f64,
    /// Capacity of the live change feed.
    pub event_buffer: usize,
    /// Queries search their origin (±across × ±along, see [origin_search]) with
    /// the yaw by default (*default* false: the SPEC's yaw-only search).
    pub query_origin_search: bool,
    /// Memory for full descriptors loaded on demand by queries (MiB); the
    /// screens and stand-ins every query ranks by stay resident besides.
    pub descriptor_cache_mib: usize,
}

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
                auto_join_threshold: r.auto_join.threshold,
                auto_join_threshold_near: r.auto_join.threshold_near,
                auto_join_margin: r.auto_join.margin,
                auto_join_max_distance_m: r.auto_join.max_distance_m,
                hold_yaw_below: r.hold_yaw_below,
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

    /// The effective values as TOML (what `serve --print-config` shows).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print: {e}\n"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Sources;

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
    fn the_shipped_tuned_config_loads() {
        let text = include_str!("../../docker/landmark-registry.toml");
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
}
