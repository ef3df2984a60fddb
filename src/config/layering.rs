//! The layers of the configuration, lowest to highest precedence: built-in
//! defaults, a TOML file (or text), `LANDMARK_*` environment variables and
//! command-line flags, merged as TOML trees before one strict deserialisation;
//! each key remembers which layer set it, so an error names its source.

use std::path::PathBuf;

use toml::{Table, Value};

use super::schema::Config;
use super::{invalid, ConfigError};
use crate::vision::Recipe;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatiogram::BinModel;

    fn write(text: &str) -> tempfile::NamedTempFile {
        use std::io::Write;
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(text.as_bytes()).unwrap();
        f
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
            flag_error(Flag::set("registry.auto_join_threshold", "2")),
            "registry.auto_join_threshold (from --set registry.auto_join_threshold): \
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
