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
//!
//! One file per job: `engine` (the connection, the dialect, statements built
//! piece by piece), `columns` (typed reads that report damage), then one per
//! table: `landmarks`, `aspects`, `observations`, `sensors` (with robots),
//! `events`, `index_records`, `keys` and the `list`ing of summaries.

mod aspects;
mod columns;
mod engine;
mod events;
mod index_records;
mod keys;
mod landmarks;
mod list;
mod observations;
mod sensors;

pub use aspects::{AspectMeta, AspectRow, Changes, NewEvent};
pub use engine::{engine_of, ChangeFeed, Counts, Engine, Store};
pub use index_records::IndexSeed;
pub use keys::KeyRow;
pub use landmarks::LandmarkRow;
pub use list::{Listing, SortValue, SummaryRow};
pub use observations::ObservationRow;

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
