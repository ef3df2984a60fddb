//! Storage through sqlx on SQLite (the embedded default) or PostgreSQL (shared by
//! several service processes): landmarks, aspects with provenance, idempotency
//! records, robots, sensors and the event log. The source of truth; each
//! process's in-memory index is built from it at start-up and, on PostgreSQL,
//! follows the other processes' writes through the event log ([`ChangeFeed`]).
//!
//! One code path serves both engines: queries are written once with `$N`
//! placeholders (both accept them) and run on sqlx's `Any` driver; the few
//! dialect differences are [`Engine`] methods, and each engine has its own
//! migrations (`migrations/sqlite`, `migrations/postgres`) of the same schema.
//!
//! Durability: SQLite runs a WAL journal with `synchronous = FULL`; PostgreSQL
//! commits are durable by its defaults. Either way a transaction is on disk
//! before `commit` returns, so an acknowledged write survives a killed process.
//! On SQLite writers are serialised by the caller (one registry per database
//! file); on PostgreSQL several processes write at once, guarded by unique keys
//! (idempotency) and version checks (fusion), and the event log is numbered in
//! commit order (see the events trigger in `migrations/postgres`).

use std::path::Path;
use std::time::Duration;

use sqlx::any::{AnyArguments, AnyConnectOptions, AnyPoolOptions, AnyRow};
use sqlx::{AnyPool, Arguments, ConnectOptions, Row};

mod keys;
mod list;
pub use keys::KeyRow;
pub use list::{Listing, SortValue, SummaryRow};

use crate::domain::{
    AspectInfo, AspectSource, EventKind, LandmarkEvent, Pose, Provenance, Sensor, YawSource,
};
use crate::spatiogram::Spatiogram;
use crate::wire::{decode_spatiogram_blob, encode_spatiogram_blob};

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database error: {0}")]
    Database(#[from] sqlx::Error),
    #[error("migration failed: {0}")]
    Migration(#[from] sqlx::migrate::MigrateError),
    /// A row that cannot be read back (corrupt descriptor, unknown enum value).
    #[error("corrupt row {table}/{id}: {reason}")]
    Corrupt {
        table: &'static str,
        id: String,
        reason: String,
    },
    /// The (robot, observation id) pair is already recorded.
    #[error("observation already recorded")]
    DuplicateObservation,
    /// The landmark changed (or vanished) since it was read: optimistic check failed.
    #[error("landmark {0} changed concurrently")]
    VersionConflict(String),
    #[error("landmark {0} already exists")]
    DuplicateLandmark(String),
    #[error("aspect {0} already exists")]
    DuplicateAspect(String),
    /// An operation this database engine does not offer.
    #[error("{0}")]
    Unsupported(&'static str),
}

pub type Result<T, E = StoreError> = std::result::Result<T, E>;

/// A landmark entry as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkRow {
    pub id: String,
    pub label: String,
    pub position: Option<[f64; 3]>,
    pub map_aligned: bool,
    pub version: i64,
    pub aspect_count: i64,
    pub descriptor: Spatiogram,
    pub created_at_ms: i64,
    pub updated_at_ms: i64,
}

/// An aspect with its own spatiogram (in its view frame).
#[derive(Debug, Clone, PartialEq)]
pub struct AspectRow {
    pub info: AspectInfo,
    pub spatiogram: Spatiogram,
}

/// Provenance summary of one aspect, enough for query filters.
#[derive(Debug, Clone, PartialEq)]
pub struct AspectMeta {
    pub robot_id: String,
    pub sensor_id: String,
    pub captured_at_ms: i64,
}

/// The first result of an idempotent request.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservationRow {
    pub robot_id: String,
    pub observation_id: String,
    pub request_hash: Vec<u8>,
    pub landmark_id: String,
    pub aspect_id: String,
    pub created: bool,
    pub view_yaw_deg: f64,
    pub yaw_source: YawSource,
    pub similarity: Option<f64>,
    pub points: u64,
}

/// What building a landmark's index entry needs besides its descriptor, with its
/// stored index record when that is of `format` and of the landmark's version.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexSeed {
    pub id: String,
    pub label: String,
    pub position: Option<[f64; 3]>,
    pub version: i64,
    pub record: Option<Vec<u8>>,
}

/// Row counts, for tests and metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counts {
    pub landmarks: i64,
    pub aspects: i64,
    pub observations: i64,
    pub events: i64,
}

/// The database engine behind a [`Store`], and its dialect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    Sqlite,
    Postgres,
}

impl Engine {
    /// A case-folded sort key for `column` (ASCII folding on both engines).
    pub(crate) fn folded(self, column: &str) -> String {
        match self {
            Engine::Sqlite => format!("{column} COLLATE NOCASE"),
            Engine::Postgres => format!("lower({column})"),
        }
    }

    /// The distinct values of `column` over a group, comma-separated.
    pub(crate) fn joined_distinct(self, column: &str) -> String {
        match self {
            Engine::Sqlite => format!("group_concat(DISTINCT {column})"),
            Engine::Postgres => format!("string_agg(DISTINCT {column}, ',')"),
        }
    }

    /// The SQL function giving the 1-based position of a substring (0: absent).
    pub(crate) fn position_fn(self) -> &'static str {
        match self {
            Engine::Sqlite => "instr",
            Engine::Postgres => "strpos",
        }
    }
}

/// Where a store lives: a `postgres://` (or `postgresql://`) URL, or else the
/// path of a SQLite file.
pub fn engine_of(db: &Path) -> Engine {
    match db.to_str() {
        Some(s) if s.starts_with("postgres://") || s.starts_with("postgresql://") => {
            Engine::Postgres
        }
        _ => Engine::Sqlite,
    }
}

#[derive(Debug, Clone)]
pub struct Store {
    pool: AnyPool,
    engine: Engine,
    /// The PostgreSQL URL, for the change feed's own connection.
    url: Option<String>,
}

/// The channel the events trigger announces on (`migrations/postgres`).
const EVENTS_CHANNEL: &str = "landmark_events";

/// A listening connection to a shared database's event announcements. An
/// announcement is only a hint to read the event log (which is what counts):
/// notifications sent while the connection was down are lost, so a reader
/// catches up from the log after every wake-up, and polls it now and then.
pub struct ChangeFeed {
    listener: sqlx::postgres::PgListener,
}

impl ChangeFeed {
    /// Wait for an announcement, or for the connection to drop (it reconnects
    /// on the next call); an error means reconnecting failed.
    pub async fn wait(&mut self) -> Result<()> {
        self.listener.try_recv().await?;
        Ok(())
    }
}

/// A statement built piece by piece with numbered placeholders (`$1`, `$2`, …),
/// which both engines accept (sqlx's own builder writes `?` for `Any`).
pub(crate) struct Sql {
    text: String,
    args: AnyArguments,
}

impl Sql {
    pub(crate) fn new(head: &str) -> Self {
        Self {
            text: head.to_string(),
            args: AnyArguments::default(),
        }
    }

    pub(crate) fn push(&mut self, sql: &str) -> &mut Self {
        self.text.push_str(sql);
        self
    }

    pub(crate) fn bind<T>(&mut self, value: T) -> &mut Self
    where
        T: for<'q> sqlx::Encode<'q, sqlx::Any> + sqlx::Type<sqlx::Any> + Send,
    {
        self.bind_with(value, str::to_string)
    }

    /// Bind `value` and write `expression(its placeholder)`.
    pub(crate) fn bind_with<T>(
        &mut self,
        value: T,
        expression: impl Fn(&str) -> String,
    ) -> &mut Self
    where
        T: for<'q> sqlx::Encode<'q, sqlx::Any> + sqlx::Type<sqlx::Any> + Send,
    {
        self.args
            .add(value)
            .expect("encoding a plain value into Any arguments does not fail");
        let placeholder = format!("${}", self.args.len());
        self.text.push_str(&expression(&placeholder));
        self
    }

    pub(crate) async fn fetch_all(self, pool: &AnyPool) -> Result<Vec<AnyRow>> {
        Ok(sqlx::query_with(sqlx::AssertSqlSafe(self.text), self.args)
            .fetch_all(pool)
            .await?)
    }

    pub(crate) async fn fetch_optional(self, pool: &AnyPool) -> Result<Option<AnyRow>> {
        Ok(sqlx::query_with(sqlx::AssertSqlSafe(self.text), self.args)
            .fetch_optional(pool)
            .await?)
    }
}

fn corrupt(table: &'static str, id: &str, reason: impl Into<String>) -> StoreError {
    StoreError::Corrupt {
        table,
        id: id.to_string(),
        reason: reason.into(),
    }
}

/// Typed column reads that report a foreign or damaged database as
/// [`StoreError::Corrupt`] (naming table, row and column) instead of panicking.
struct Columns<'r> {
    row: &'r AnyRow,
    table: &'static str,
    id: String,
}

impl<'r> Columns<'r> {
    /// The landmark's map position: all three coordinates, or none.
    fn map_position(&self) -> Result<Option<[f64; 3]>> {
        Ok(
            match (
                self.get::<Option<f64>>("map_x")?,
                self.get::<Option<f64>>("map_y")?,
                self.get::<Option<f64>>("map_z")?,
            ) {
                (Some(x), Some(y), Some(z)) => Some([x, y, z]),
                _ => None,
            },
        )
    }

    /// A reader for `row` of `table`, identified in errors by its `key` column.
    fn new(row: &'r AnyRow, table: &'static str, key: &str) -> Result<Self> {
        let id = match row.try_get::<String, _>(key) {
            Ok(id) => id,
            Err(e) => return Err(corrupt(table, "?", format!("column {key}: {e}"))),
        };
        Ok(Self { row, table, id })
    }

    /// A reader for a row without a text key (e.g. events, keyed by sequence).
    fn keyed(row: &'r AnyRow, table: &'static str, id: String) -> Self {
        Self { row, table, id }
    }

    fn get<T>(&self, column: &str) -> Result<T>
    where
        T: sqlx::Decode<'r, sqlx::Any> + sqlx::Type<sqlx::Any>,
    {
        self.row
            .try_get(column)
            .map_err(|e| corrupt(self.table, &self.id, format!("column {column}: {e}")))
    }

    fn corrupt(&self, reason: impl Into<String>) -> StoreError {
        corrupt(self.table, &self.id, reason)
    }
}

/// `head` (ending in `IN (`) followed by `ids` as bound parameters and `)`.
fn in_list(head: &'static str, ids: &[&str]) -> Sql {
    let mut q = Sql::new(head);
    for (i, id) in ids.iter().enumerate() {
        if i > 0 {
            q.push(", ");
        }
        q.bind(id.to_string());
    }
    q.push(")");
    q
}

fn is_unique_violation(e: &sqlx::Error) -> bool {
    matches!(e, sqlx::Error::Database(db) if db.is_unique_violation())
}

/// A unique-constraint violation as `duplicate`, anything else as it is.
fn unique_as(duplicate: impl FnOnce() -> StoreError) -> impl FnOnce(sqlx::Error) -> StoreError {
    move |e| {
        if is_unique_violation(&e) {
            duplicate()
        } else {
            e.into()
        }
    }
}

impl Store {
    /// Open the store at `db` and apply its engine's migrations: a `postgres://`
    /// URL, or else a SQLite file (created if missing).
    pub async fn open(db: &Path) -> Result<Store> {
        sqlx::any::install_default_drivers();
        match engine_of(db) {
            Engine::Postgres => {
                let url = db.to_string_lossy().into_owned();
                let options: AnyConnectOptions = url.parse()?;
                let pool = AnyPoolOptions::new()
                    .max_connections(8)
                    .acquire_timeout(Duration::from_secs(30))
                    .connect_with(options)
                    .await?;
                // The migrator holds an advisory lock: replicas starting at once
                // migrate one after the other.
                sqlx::migrate!("./migrations/postgres").run(&pool).await?;
                Ok(Store {
                    pool,
                    engine: Engine::Postgres,
                    url: Some(url),
                })
            }
            Engine::Sqlite => {
                let options = sqlx::sqlite::SqliteConnectOptions::new()
                    .filename(db)
                    .create_if_missing(true);
                let options = AnyConnectOptions::from_url(&options.to_url_lossy())?;
                let pool = AnyPoolOptions::new()
                    .max_connections(8)
                    .after_connect(|conn, _| {
                        Box::pin(async move {
                            // WAL: readers run beside the writer; FULL: the WAL is
                            // fsynced at every commit.
                            sqlx::raw_sql(
                                "PRAGMA journal_mode = WAL; PRAGMA synchronous = FULL; \
                                 PRAGMA foreign_keys = ON; PRAGMA busy_timeout = 10000;",
                            )
                            .execute(conn)
                            .await?;
                            Ok(())
                        })
                    })
                    .connect_with(options)
                    .await?;
                sqlx::migrate!("./migrations/sqlite").run(&pool).await?;
                Ok(Store {
                    pool,
                    engine: Engine::Sqlite,
                    url: None,
                })
            }
        }
    }

    /// Whether other service processes may write to this database (PostgreSQL):
    /// then the index follows the event log ([`Store::change_feed`]).
    pub fn is_shared(&self) -> bool {
        self.engine == Engine::Postgres
    }

    pub async fn close(&self) {
        self.pool.close().await;
    }

    /// Fold the WAL into the main file (SQLite, on shutdown; keeps the WAL small).
    pub async fn checkpoint(&self) -> Result<()> {
        if self.engine == Engine::Sqlite {
            sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)")
                .execute(&self.pool)
                .await?;
        }
        Ok(())
    }

    /// A consistent copy of the whole database, taken online (SQLite's `VACUUM
    /// INTO`). On PostgreSQL the database's own tools do this better.
    pub async fn backup_to(&self, path: &Path) -> Result<()> {
        if self.engine == Engine::Postgres {
            return Err(StoreError::Unsupported(
                "backup files are for SQLite; on PostgreSQL use pg_dump (or the \
                 export operation for a portable document)",
            ));
        }
        sqlx::query("VACUUM INTO $1")
            .bind(path.to_string_lossy().into_owned())
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    pub async fn counts(&self) -> Result<Counts> {
        let row = sqlx::query(
            "SELECT (SELECT COUNT(*) FROM landmarks), (SELECT COUNT(*) FROM aspects), \
             (SELECT COUNT(*) FROM observations), (SELECT COUNT(*) FROM events)",
        )
        .fetch_one(&self.pool)
        .await?;
        let count = |i: usize| {
            row.try_get::<i64, _>(i)
                .map_err(|e| corrupt("counts", &i.to_string(), e.to_string()))
        };
        Ok(Counts {
            landmarks: count(0)?,
            aspects: count(1)?,
            observations: count(2)?,
            events: count(3)?,
        })
    }

    // ---- reads ----

    fn landmark_from_row(row: &AnyRow) -> Result<LandmarkRow> {
        let c = Columns::new(row, "landmarks", "id")?;
        let blob: Vec<u8> = c.get("descriptor")?;
        let descriptor = decode_spatiogram_blob(&blob).map_err(|e| c.corrupt(e.to_string()))?;
        let position = c.map_position()?;
        Ok(LandmarkRow {
            label: c.get("label")?,
            position,
            map_aligned: c.get::<i64>("map_aligned")? != 0,
            version: c.get("version")?,
            aspect_count: c.get("aspect_count")?,
            descriptor,
            created_at_ms: c.get("created_at")?,
            updated_at_ms: c.get("updated_at")?,
            id: c.id,
        })
    }

    fn aspect_info_from_row(row: &AnyRow) -> Result<AspectInfo> {
        let c = Columns::new(row, "aspects", "id")?;
        let yaw_source = YawSource::parse(&c.get::<String>("yaw_source")?)
            .ok_or_else(|| c.corrupt("yaw_source"))?;
        let source =
            AspectSource::parse(&c.get::<String>("source")?).ok_or_else(|| c.corrupt("source"))?;
        let pose = match (
            c.get::<Option<f64>>("pose_x")?,
            c.get::<Option<f64>>("pose_y")?,
        ) {
            (Some(x), Some(y)) => {
                let q = [
                    c.get::<Option<f64>>("pose_qw")?,
                    c.get::<Option<f64>>("pose_qx")?,
                    c.get::<Option<f64>>("pose_qy")?,
                    c.get::<Option<f64>>("pose_qz")?,
                ];
                Some(Pose {
                    x,
                    y,
                    z: c.get::<Option<f64>>("pose_z")?.unwrap_or(0.0),
                    yaw_deg: c.get("pose_yaw_deg")?,
                    quaternion: match q {
                        [Some(w), Some(x), Some(y), Some(z)] => Some([w, x, y, z]),
                        _ => None,
                    },
                })
            }
            _ => None,
        };
        Ok(AspectInfo {
            landmark_id: c.get("landmark_id")?,
            provenance: Provenance {
                robot_id: c.get("robot_id")?,
                sensor_id: c.get("sensor_id")?,
                pose,
                captured_at_ms: c.get("captured_at")?,
            },
            view_yaw_deg: c.get("view_yaw_deg")?,
            yaw_source,
            source,
            points: c.get::<i64>("points")? as u64,
            observation_id: c.get("observation_id")?,
            created_at_ms: c.get("created_at")?,
            anchored: c.get::<i64>("anchored")? != 0,
            id: c.id,
        })
    }

    fn aspect_from_row(row: &AnyRow) -> Result<AspectRow> {
        let info = Self::aspect_info_from_row(row)?;
        let c = Columns::keyed(row, "aspects", info.id.clone());
        let blob: Vec<u8> = c.get("spatiogram")?;
        let spatiogram = decode_spatiogram_blob(&blob).map_err(|e| c.corrupt(e.to_string()))?;
        Ok(AspectRow { info, spatiogram })
    }

    pub async fn landmark(&self, id: &str) -> Result<Option<LandmarkRow>> {
        let row = sqlx::query("SELECT * FROM landmarks WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(Self::landmark_from_row).transpose()
    }

    /// The current descriptors of `ids` with their versions (those still stored),
    /// for the index's on-demand loading of full descriptors.
    pub async fn descriptors(&self, ids: &[&str]) -> Result<Vec<(String, i64, Spatiogram)>> {
        if ids.is_empty() {
            return Ok(Vec::new());
        }
        let rows = in_list(
            "SELECT id, version, descriptor FROM landmarks WHERE id IN (",
            ids,
        )
        .fetch_all(&self.pool)
        .await?;
        // Decoding validates every component: in parallel, since a query waits
        // on it (BENCHMARKS.md, "Fleet scale").
        use rayon::prelude::*;
        rows.par_iter()
            .map(|row| {
                let c = Columns::new(row, "landmarks", "id")?;
                let blob: Vec<u8> = c.get("descriptor")?;
                let descriptor =
                    decode_spatiogram_blob(&blob).map_err(|e| c.corrupt(e.to_string()))?;
                Ok((c.id.clone(), c.get("version")?, descriptor))
            })
            .collect()
    }

    /// Which of `aspect_ids` are stored, with the landmark each belongs to.
    pub async fn stored_aspects(&self, aspect_ids: &[&str]) -> Result<Vec<(String, String)>> {
        let mut found = Vec::new();
        // SQLite's bound-parameter limit is 32766; stay well below it
        for chunk in aspect_ids.chunks(500) {
            let q = in_list("SELECT id, landmark_id FROM aspects WHERE id IN (", chunk);
            for row in q.fetch_all(&self.pool).await? {
                let c = Columns::new(&row, "aspects", "id")?;
                found.push((c.id.clone(), c.get("landmark_id")?));
            }
        }
        Ok(found)
    }

    /// Every landmark's index seed with its aspects' provenance, without decoding
    /// a descriptor; index records of another format or version are left out.
    /// Handed to `on_chunk` `chunk` seeds at a time as the rows arrive (one
    /// query, one snapshot), so that decoding one chunk overlaps reading the next.
    pub async fn load_index_seeds(
        &self,
        format: i64,
        chunk: usize,
        mut on_chunk: impl FnMut(Vec<(IndexSeed, Vec<AspectMeta>)>),
    ) -> Result<()> {
        use futures_util::TryStreamExt;
        let mut by_landmark = self.aspect_metas().await?;
        let mut rows = sqlx::query(
            "SELECT l.id, l.label, l.map_x, l.map_y, l.map_z, l.version, r.record \
             FROM landmarks l LEFT JOIN index_records r \
             ON r.landmark_id = l.id AND r.version = l.version AND r.format = $1 ORDER BY l.id",
        )
        .bind(format)
        .fetch(&self.pool);
        let mut seeds = Vec::with_capacity(chunk);
        while let Some(row) = rows.try_next().await? {
            seeds.push(Self::index_seed(&row, &mut by_landmark)?);
            if seeds.len() == chunk {
                on_chunk(std::mem::replace(&mut seeds, Vec::with_capacity(chunk)));
            }
        }
        if !seeds.is_empty() {
            on_chunk(seeds);
        }
        Ok(())
    }

    fn index_seed(
        row: &AnyRow,
        by_landmark: &mut std::collections::HashMap<String, Vec<AspectMeta>>,
    ) -> Result<(IndexSeed, Vec<AspectMeta>)> {
        let c = Columns::new(row, "landmarks", "id")?;
        let position = c.map_position()?;
        let seed = IndexSeed {
            label: c.get("label")?,
            position,
            version: c.get("version")?,
            record: c.get("record")?,
            id: c.id.clone(),
        };
        let meta = by_landmark.remove(&seed.id).unwrap_or_default();
        Ok((seed, meta))
    }

    /// Store index records (landmark id, version, record) in one transaction,
    /// replacing older ones.
    pub async fn put_index_records(
        &self,
        records: &[(String, i64, Vec<u8>)],
        format: i64,
    ) -> Result<()> {
        let mut tx = self.pool.begin().await?;
        for (id, version, record) in records {
            sqlx::query(
                "INSERT INTO index_records (landmark_id, version, format, record) VALUES ($1, $2, $3, $4) \
                 ON CONFLICT(landmark_id) DO UPDATE SET version = excluded.version, \
                 format = excluded.format, record = excluded.record",
            )
            .bind(id)
            .bind(version)
            .bind(format)
            .bind(record)
            .execute(&mut *tx)
            .await?;
        }
        tx.commit().await?;
        Ok(())
    }

    /// Forget index records of landmarks no longer stored.
    pub async fn prune_index_records(&self) -> Result<u64> {
        Ok(sqlx::query(
            "DELETE FROM index_records WHERE landmark_id NOT IN (SELECT id FROM landmarks)",
        )
        .execute(&self.pool)
        .await?
        .rows_affected())
    }

    /// Every aspect's provenance by landmark.
    async fn aspect_metas(&self) -> Result<std::collections::HashMap<String, Vec<AspectMeta>>> {
        let metas = sqlx::query("SELECT landmark_id, robot_id, sensor_id, captured_at FROM aspects ORDER BY landmark_id")
            .fetch_all(&self.pool)
            .await?;
        let mut by_landmark: std::collections::HashMap<String, Vec<AspectMeta>> =
            std::collections::HashMap::new();
        for m in &metas {
            let c = Columns::new(m, "aspects", "landmark_id")?;
            let meta = AspectMeta {
                robot_id: c.get("robot_id")?,
                sensor_id: c.get("sensor_id")?,
                captured_at_ms: c.get("captured_at")?,
            };
            by_landmark.entry(c.id).or_default().push(meta);
        }
        Ok(by_landmark)
    }

    /// All aspects of a landmark with their spatiograms (for fusion and rebuild).
    pub async fn aspects_of(&self, landmark_id: &str) -> Result<Vec<AspectRow>> {
        let rows = sqlx::query("SELECT * FROM aspects WHERE landmark_id = $1 ORDER BY id")
            .bind(landmark_id)
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(Self::aspect_from_row).collect()
    }

    /// One aspect of a landmark with its spatiogram, if both exist.
    pub async fn aspect(&self, landmark_id: &str, aspect_id: &str) -> Result<Option<AspectRow>> {
        let row = sqlx::query("SELECT * FROM aspects WHERE landmark_id = $1 AND id = $2")
            .bind(landmark_id)
            .bind(aspect_id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(Self::aspect_from_row).transpose()
    }

    /// A page of landmarks in id order (ids are time-ordered UUIDv7s).
    pub async fn list_landmarks(
        &self,
        limit: u32,
        after: Option<&str>,
    ) -> Result<Vec<LandmarkRow>> {
        let rows = sqlx::query("SELECT * FROM landmarks WHERE id > $1 ORDER BY id LIMIT $2")
            .bind(after.unwrap_or(""))
            .bind(i64::from(limit))
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(Self::landmark_from_row).collect()
    }

    /// A page of a landmark's aspects (without their spatiograms).
    pub async fn list_aspects(
        &self,
        landmark_id: &str,
        limit: u32,
        after: Option<&str>,
    ) -> Result<Vec<AspectInfo>> {
        let rows = sqlx::query(
            "SELECT id, landmark_id, robot_id, sensor_id, pose_x, pose_y, pose_z, pose_yaw_deg, pose_qw, pose_qx, \
             pose_qy, pose_qz, view_yaw_deg, yaw_source, source, captured_at, points, observation_id, created_at, \
             anchored FROM aspects WHERE landmark_id = $1 AND id > $2 ORDER BY id LIMIT $3",
        )
        .bind(landmark_id)
        .bind(after.unwrap_or(""))
        .bind(i64::from(limit))
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(Self::aspect_info_from_row).collect()
    }

    pub async fn observation(
        &self,
        robot_id: &str,
        observation_id: &str,
    ) -> Result<Option<ObservationRow>> {
        let row =
            sqlx::query("SELECT * FROM observations WHERE robot_id = $1 AND observation_id = $2")
                .bind(robot_id)
                .bind(observation_id)
                .fetch_optional(&self.pool)
                .await?;
        row.map(|r| {
            let c = Columns::new(&r, "observations", "observation_id")?;
            Ok(ObservationRow {
                robot_id: c.get("robot_id")?,
                request_hash: c.get("request_hash")?,
                yaw_source: YawSource::parse(&c.get::<String>("yaw_source")?)
                    .ok_or_else(|| c.corrupt("yaw_source"))?,
                landmark_id: c.get("landmark_id")?,
                aspect_id: c.get("aspect_id")?,
                created: c.get::<i64>("created")? != 0,
                view_yaw_deg: c.get("view_yaw_deg")?,
                similarity: c.get("similarity")?,
                points: c.get::<i64>("points")? as u64,
                observation_id: c.id,
            })
        })
        .transpose()
    }

    fn sensor_from_row(r: &AnyRow) -> Result<Sensor> {
        let c = Columns::new(r, "sensors", "id")?;
        let camera = match (c.get::<Option<f64>>("fx")?, c.get::<Option<i64>>("width")?) {
            (Some(fx), Some(width)) => Some(crate::vision::Camera {
                fx,
                fy: c.get::<Option<f64>>("fy")?.unwrap_or(fx),
                cx: c.get::<Option<f64>>("cx")?.unwrap_or(0.0),
                cy: c.get::<Option<f64>>("cy")?.unwrap_or(0.0),
                baseline_m: c.get::<Option<f64>>("baseline_m")?.unwrap_or(0.0),
                doffs: c.get::<Option<f64>>("doffs")?.unwrap_or(0.0),
                width: width as u32,
                height: c.get::<Option<i64>>("height")?.unwrap_or(0) as u32,
            }),
            _ => None,
        };
        let depth_range_m = match (
            c.get::<Option<f64>>("near_m")?,
            c.get::<Option<f64>>("far_m")?,
        ) {
            (Some(near), Some(far)) => Some([near, far]),
            _ => None,
        };
        Ok(Sensor {
            robot_id: c.get("robot_id")?,
            camera,
            mount_height_m: c.get("mount_height_m")?,
            depth_range_m,
            registered_at_ms: c.get("registered_at")?,
            updated_at_ms: c.get("updated_at")?,
            id: c.id,
        })
    }

    pub async fn sensor(&self, id: &str) -> Result<Option<Sensor>> {
        let row = sqlx::query("SELECT * FROM sensors WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(Self::sensor_from_row).transpose()
    }

    /// A page of sensors in id order (registered and only-seen ones).
    pub async fn list_sensors(&self, limit: u32, after: Option<&str>) -> Result<Vec<Sensor>> {
        let rows = sqlx::query("SELECT * FROM sensors WHERE id > $1 ORDER BY id LIMIT $2")
            .bind(after.unwrap_or(""))
            .bind(i64::from(limit))
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(Self::sensor_from_row).collect()
    }

    /// The stored versions of those of `ids` still stored.
    pub async fn versions(&self, ids: &[&str]) -> Result<Vec<(String, i64)>> {
        if ids.is_empty() {
            return Ok(Vec::new());
        }
        let rows = in_list("SELECT id, version FROM landmarks WHERE id IN (", ids)
            .fetch_all(&self.pool)
            .await?;
        rows.iter()
            .map(|row| {
                let c = Columns::new(row, "landmarks", "id")?;
                Ok((c.id.clone(), c.get("version")?))
            })
            .collect()
    }

    /// The provenance of one landmark's aspects (what its index entry filters on).
    pub async fn aspect_metas_of(&self, landmark_id: &str) -> Result<Vec<AspectMeta>> {
        let rows = sqlx::query(
            "SELECT id, robot_id, sensor_id, captured_at FROM aspects WHERE landmark_id = $1 ORDER BY id",
        )
        .bind(landmark_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|row| {
                let c = Columns::new(row, "aspects", "id")?;
                Ok(AspectMeta {
                    robot_id: c.get("robot_id")?,
                    sensor_id: c.get("sensor_id")?,
                    captured_at_ms: c.get("captured_at")?,
                })
            })
            .collect()
    }

    /// Announcements of new events from every process writing to this database
    /// (PostgreSQL's LISTEN/NOTIFY); `None` on SQLite, which has one writer.
    pub async fn change_feed(&self) -> Result<Option<ChangeFeed>> {
        let Some(url) = &self.url else {
            return Ok(None);
        };
        let mut listener = sqlx::postgres::PgListener::connect(url).await?;
        listener.listen(EVENTS_CHANNEL).await?;
        Ok(Some(ChangeFeed { listener }))
    }

    /// The newest event's sequence number (0 when there is none).
    pub async fn last_event_sequence(&self) -> Result<i64> {
        let row = sqlx::query("SELECT COALESCE(MAX(seq), 0) AS last FROM events")
            .fetch_one(&self.pool)
            .await?;
        row.try_get("last")
            .map_err(|e| corrupt("events", "*", format!("column seq: {e}")))
    }

    /// Events after `sequence`, oldest first (for watchers catching up).
    pub async fn events_after(&self, sequence: i64, limit: u32) -> Result<Vec<LandmarkEvent>> {
        let rows = sqlx::query("SELECT * FROM events WHERE seq > $1 ORDER BY seq LIMIT $2")
            .bind(sequence)
            .bind(i64::from(limit))
            .fetch_all(&self.pool)
            .await?;
        rows.iter()
            .map(|r| {
                let seq: i64 = r
                    .try_get("seq")
                    .map_err(|e| corrupt("events", "?", format!("column seq: {e}")))?;
                let c = Columns::keyed(r, "events", seq.to_string());
                Ok(LandmarkEvent {
                    sequence: seq,
                    kind: EventKind::parse(&c.get::<String>("kind")?)
                        .ok_or_else(|| c.corrupt("kind"))?,
                    landmark_id: c.get("landmark_id")?,
                    aspect_id: c.get("aspect_id")?,
                    version: c.get("version")?,
                    at_ms: c.get("at")?,
                })
            })
            .collect()
    }

    // ---- writes (each one transaction; the caller serialises writers) ----

    /// A new landmark with its first aspect (and idempotency record).
    pub async fn insert_landmark(
        &self,
        landmark: &LandmarkRow,
        aspect: &AspectRow,
        observation: Option<&ObservationRow>,
    ) -> Result<LandmarkEvent> {
        let mut tx = self.pool.begin().await?;
        if let Some(obs) = observation {
            insert_observation(&mut tx, obs).await?;
        }
        upsert_provenance(&mut tx, &aspect.info.provenance, aspect.info.created_at_ms).await?;
        insert_landmark_row(&mut tx, landmark).await?;
        insert_aspect(&mut tx, aspect).await?;
        let event = insert_event(
            &mut tx,
            EventKind::Created,
            &landmark.id,
            Some(&aspect.info.id),
            landmark.version,
            landmark.updated_at_ms,
        )
        .await?;
        tx.commit().await?;
        Ok(event)
    }

    /// Landmarks with all their aspects, in one transaction (import, bulk load).
    /// All or nothing: a duplicate id fails the whole batch.
    pub async fn insert_imported(
        &self,
        batch: &[(LandmarkRow, Vec<AspectRow>)],
    ) -> Result<Vec<LandmarkEvent>> {
        let mut tx = self.pool.begin().await?;
        let mut events = Vec::with_capacity(batch.len());
        for (landmark, aspects) in batch {
            for a in aspects {
                upsert_provenance(&mut tx, &a.info.provenance, a.info.created_at_ms).await?;
            }
            insert_landmark_row(&mut tx, landmark).await?;
            for a in aspects {
                insert_aspect(&mut tx, a).await?;
            }
            events.push(
                insert_event(
                    &mut tx,
                    EventKind::Created,
                    &landmark.id,
                    None,
                    landmark.version,
                    landmark.updated_at_ms,
                )
                .await?,
            );
        }
        tx.commit().await?;
        Ok(events)
    }

    /// A new aspect and the landmark's recomputed entry, if the landmark is still at
    /// `expected_version` (optimistic check: a concurrent change is never overwritten).
    pub async fn append_aspect(
        &self,
        landmark: &LandmarkRow,
        expected_version: i64,
        aspect: &AspectRow,
        observation: Option<&ObservationRow>,
    ) -> Result<LandmarkEvent> {
        let mut tx = self.pool.begin().await?;
        if let Some(obs) = observation {
            insert_observation(&mut tx, obs).await?;
        }
        upsert_provenance(&mut tx, &aspect.info.provenance, aspect.info.created_at_ms).await?;
        update_landmark(&mut tx, landmark, expected_version).await?;
        insert_aspect(&mut tx, aspect).await?;
        let event = insert_event(
            &mut tx,
            EventKind::Fused,
            &landmark.id,
            Some(&aspect.info.id),
            landmark.version,
            landmark.updated_at_ms,
        )
        .await?;
        tx.commit().await?;
        Ok(event)
    }

    /// Replace a landmark's entry (rebuild from its aspects).
    pub async fn replace_entry(
        &self,
        landmark: &LandmarkRow,
        expected_version: i64,
    ) -> Result<LandmarkEvent> {
        let mut tx = self.pool.begin().await?;
        update_landmark(&mut tx, landmark, expected_version).await?;
        let event = insert_event(
            &mut tx,
            EventKind::Rebuilt,
            &landmark.id,
            None,
            landmark.version,
            landmark.updated_at_ms,
        )
        .await?;
        tx.commit().await?;
        Ok(event)
    }

    /// Delete a landmark and its aspects; `None` if it does not exist.
    pub async fn delete_landmark(&self, id: &str, at_ms: i64) -> Result<Option<LandmarkEvent>> {
        let mut tx = self.pool.begin().await?;
        let version: Option<i64> =
            sqlx::query_scalar("SELECT version FROM landmarks WHERE id = $1")
                .bind(id)
                .fetch_optional(&mut *tx)
                .await?;
        let Some(version) = version else {
            return Ok(None);
        };
        sqlx::query("DELETE FROM landmarks WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        let event = insert_event(&mut tx, EventKind::Deleted, id, None, version + 1, at_ms).await?;
        tx.commit().await?;
        Ok(Some(event))
    }

    /// Record a sensor's intrinsics and mount (from a frame or an admin call).
    /// Register (or re-register) a sensor: every field is replaced.
    pub async fn register_sensor(&self, sensor: &Sensor) -> Result<()> {
        let c = sensor.camera;
        let range = sensor.depth_range_m;
        sqlx::query(
            "INSERT INTO sensors (id, robot_id, fx, fy, cx, cy, baseline_m, doffs, width, height, \
             mount_height_m, near_m, far_m, registered_at, updated_at) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15) ON CONFLICT (id) DO UPDATE SET \
             robot_id = excluded.robot_id, fx = excluded.fx, fy = excluded.fy, cx = excluded.cx, \
             cy = excluded.cy, baseline_m = excluded.baseline_m, doffs = excluded.doffs, \
             width = excluded.width, height = excluded.height, \
             mount_height_m = excluded.mount_height_m, near_m = excluded.near_m, \
             far_m = excluded.far_m, registered_at = coalesce(sensors.registered_at, excluded.registered_at), \
             updated_at = excluded.updated_at",
        )
        .bind(&sensor.id)
        .bind(&sensor.robot_id)
        .bind(c.map(|c| c.fx))
        .bind(c.map(|c| c.fy))
        .bind(c.map(|c| c.cx))
        .bind(c.map(|c| c.cy))
        .bind(c.map(|c| c.baseline_m))
        .bind(c.map(|c| c.doffs))
        .bind(c.map(|c| i64::from(c.width)))
        .bind(c.map(|c| i64::from(c.height)))
        .bind(sensor.mount_height_m)
        .bind(range.map(|r| r[0]))
        .bind(range.map(|r| r[1]))
        .bind(sensor.registered_at_ms)
        .bind(sensor.updated_at_ms)
        .execute(&self.pool)
        .await?;
        Ok(())
    }
}

type Tx<'a> = sqlx::Transaction<'a, sqlx::Any>;

async fn insert_observation(tx: &mut Tx<'_>, obs: &ObservationRow) -> Result<()> {
    sqlx::query(
        "INSERT INTO observations (robot_id, observation_id, request_hash, landmark_id, aspect_id, created, \
         view_yaw_deg, yaw_source, similarity, points, created_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11)",
    )
    .bind(&obs.robot_id)
    .bind(&obs.observation_id)
    .bind(&obs.request_hash)
    .bind(&obs.landmark_id)
    .bind(&obs.aspect_id)
    .bind(i64::from(obs.created))
    .bind(obs.view_yaw_deg)
    .bind(obs.yaw_source.as_str())
    .bind(obs.similarity)
    .bind(obs.points as i64)
    .bind(crate::domain::now_ms())
    .execute(&mut **tx)
    .await
    .map_err(unique_as(|| StoreError::DuplicateObservation))?;
    Ok(())
}

async fn upsert_provenance(tx: &mut Tx<'_>, p: &Provenance, at_ms: i64) -> Result<()> {
    sqlx::query("INSERT INTO robots (id, created_at) VALUES ($1, $2) ON CONFLICT (id) DO NOTHING")
        .bind(&p.robot_id)
        .bind(at_ms)
        .execute(&mut **tx)
        .await?;
    sqlx::query("INSERT INTO sensors (id, robot_id, updated_at) VALUES ($1, $2, $3) ON CONFLICT (id) DO NOTHING")
        .bind(&p.sensor_id)
        .bind(&p.robot_id)
        .bind(at_ms)
        .execute(&mut **tx)
        .await?;
    Ok(())
}

async fn insert_landmark_row(tx: &mut Tx<'_>, landmark: &LandmarkRow) -> Result<()> {
    sqlx::query(
        "INSERT INTO landmarks (id, label, map_x, map_y, map_z, map_aligned, version, aspect_count, scheme, \
         descriptor, created_at, updated_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12)",
    )
    .bind(&landmark.id)
    .bind(&landmark.label)
    .bind(landmark.position.map(|p| p[0]))
    .bind(landmark.position.map(|p| p[1]))
    .bind(landmark.position.map(|p| p[2]))
    .bind(i64::from(landmark.map_aligned))
    .bind(landmark.version)
    .bind(landmark.aspect_count)
    .bind(landmark.descriptor.scheme().name())
    .bind(encode_spatiogram_blob(&landmark.descriptor))
    .bind(landmark.created_at_ms)
    .bind(landmark.updated_at_ms)
    .execute(&mut **tx)
    .await
    .map_err(unique_as(|| StoreError::DuplicateLandmark(landmark.id.clone())))?;
    Ok(())
}

async fn update_landmark(
    tx: &mut Tx<'_>,
    landmark: &LandmarkRow,
    expected_version: i64,
) -> Result<()> {
    let done = sqlx::query(
        "UPDATE landmarks SET label = $1, map_x = $2, map_y = $3, map_z = $4, map_aligned = $5, version = $6, \
         aspect_count = $7, scheme = $8, descriptor = $9, updated_at = $10 WHERE id = $11 AND version = $12",
    )
    .bind(&landmark.label)
    .bind(landmark.position.map(|p| p[0]))
    .bind(landmark.position.map(|p| p[1]))
    .bind(landmark.position.map(|p| p[2]))
    .bind(i64::from(landmark.map_aligned))
    .bind(landmark.version)
    .bind(landmark.aspect_count)
    .bind(landmark.descriptor.scheme().name())
    .bind(encode_spatiogram_blob(&landmark.descriptor))
    .bind(landmark.updated_at_ms)
    .bind(&landmark.id)
    .bind(expected_version)
    .execute(&mut **tx)
    .await?;
    if done.rows_affected() == 1 {
        Ok(())
    } else {
        Err(StoreError::VersionConflict(landmark.id.clone()))
    }
}

async fn insert_aspect(tx: &mut Tx<'_>, row: &AspectRow) -> Result<()> {
    let a = &row.info;
    let pose = a.provenance.pose;
    let q = pose.and_then(|p| p.quaternion);
    sqlx::query(
        "INSERT INTO aspects (id, landmark_id, robot_id, sensor_id, pose_x, pose_y, pose_z, pose_yaw_deg, pose_qw, \
         pose_qx, pose_qy, pose_qz, view_yaw_deg, yaw_source, source, captured_at, points, spatiogram, \
         observation_id, created_at, anchored) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17, $18, $19, $20, $21)",
    )
    .bind(&a.id)
    .bind(&a.landmark_id)
    .bind(&a.provenance.robot_id)
    .bind(&a.provenance.sensor_id)
    .bind(pose.map(|p| p.x))
    .bind(pose.map(|p| p.y))
    .bind(pose.map(|p| p.z))
    .bind(pose.and_then(|p| p.yaw_deg))
    .bind(q.map(|q| q[0]))
    .bind(q.map(|q| q[1]))
    .bind(q.map(|q| q[2]))
    .bind(q.map(|q| q[3]))
    .bind(a.view_yaw_deg)
    .bind(a.yaw_source.as_str())
    .bind(a.source.as_str())
    .bind(a.provenance.captured_at_ms)
    .bind(a.points as i64)
    .bind(encode_spatiogram_blob(&row.spatiogram))
    .bind(&a.observation_id)
    .bind(a.created_at_ms)
    .bind(i64::from(a.anchored))
    .execute(&mut **tx)
    .await
    .map_err(unique_as(|| StoreError::DuplicateAspect(a.id.clone())))?;
    Ok(())
}

async fn insert_event(
    tx: &mut Tx<'_>,
    kind: EventKind,
    landmark_id: &str,
    aspect_id: Option<&str>,
    version: i64,
    at_ms: i64,
) -> Result<LandmarkEvent> {
    let seq: i64 =
        sqlx::query_scalar("INSERT INTO events (kind, landmark_id, aspect_id, version, at) VALUES ($1, $2, $3, $4, $5) RETURNING seq")
            .bind(kind.as_str())
            .bind(landmark_id)
            .bind(aspect_id)
            .bind(version)
            .bind(at_ms)
            .fetch_one(&mut **tx)
            .await?;
    Ok(LandmarkEvent {
        sequence: seq,
        kind,
        landmark_id: landmark_id.to_string(),
        aspect_id: aspect_id.map(str::to_string),
        version,
        at_ms,
    })
}
