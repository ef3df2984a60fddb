//! The checks on the configuration's values, and their translation into the
//! components' settings ([`ServerConfig`]): every error names the key.

use crate::api::conn::ConnectionLimits;
use crate::api::http::HttpConfig;
use crate::api::server::{ServerConfig, TlsFiles};
use crate::registry::{AutoJoin, RegistryConfig};
use crate::spatiogram::{
    BinModel, BuildParams, CovarianceFloor, FusionParams, KMeansParams, OriginSearchParams, Scheme,
    ScreenedParams, SimilarityParams, YawSearchParams,
};
use crate::vision::{
    CentreDepth, CentreStatistic, DecodeLimits, OriginMode, PipelineParams, RangePolicy, Recipe,
    SgmParams,
};

use super::schema::Config;
use super::{invalid, ConfigError};

/// An enumerated setting by its name (the enum's one table of names).
fn named<T: std::str::FromStr<Err = crate::spatiogram::names::UnknownName>>(
    key: &str,
    value: &str,
) -> Result<T, ConfigError> {
    value
        .parse()
        .map_err(|e: crate::spatiogram::names::UnknownName| invalid(key, e.to_string()))
}

/// The largest depth a `search.*` key takes (a registry's candidates, say).
const MAX_SEARCH_DEPTH: usize = 1_000_000;

impl Config {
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
        let r = &self.registry;
        for (key, v) in [
            ("registry.auto_join_threshold", r.auto_join_threshold),
            (
                "registry.auto_join_threshold_near",
                r.auto_join_threshold_near,
            ),
            ("registry.auto_join_margin", r.auto_join_margin),
            ("registry.hold_yaw_below", r.hold_yaw_below),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(invalid(key, "must be in [0, 1]"));
            }
        }
        if !(r.auto_join_max_distance_m.is_finite() && r.auto_join_max_distance_m > 0.0) {
            return Err(invalid(
                "registry.auto_join_max_distance_m",
                "must be a positive number of metres",
            ));
        }
        let auto_join = AutoJoin {
            threshold: r.auto_join_threshold,
            threshold_near: r.auto_join_threshold_near,
            margin: r.auto_join_margin,
            max_distance_m: r.auto_join_max_distance_m,
        };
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
                auto_join,
                hold_yaw_below: self.registry.hold_yaw_below,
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

fn secs(v: f64) -> std::time::Duration {
    std::time::Duration::from_secs_f64(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Flag, Sources};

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
}
