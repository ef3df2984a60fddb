//! The database behind a [`Store`]: which engine a path names, opening it with
//! its migrations, the few dialect differences, lifecycle (checkpoint, backup,
//! close), the change feed of a shared database, and statements built piece by
//! piece ([`Sql`]).

use std::path::Path;
use std::time::Duration;

use sqlx::any::{AnyArguments, AnyConnectOptions, AnyPoolOptions, AnyRow};
use sqlx::{AnyPool, Arguments, ConnectOptions};

use super::columns::Columns;
use super::{Result, StoreError};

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
    pub(super) pool: AnyPool,
    pub(super) engine: Engine,
    /// The PostgreSQL URL, for the change feed's own connection.
    pub(super) url: Option<String>,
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
pub(super) struct Sql {
    text: String,
    args: AnyArguments,
}

impl Sql {
    pub(super) fn new(head: &str) -> Self {
        Self {
            text: head.to_string(),
            args: AnyArguments::default(),
        }
    }

    pub(super) fn push(&mut self, sql: &str) -> &mut Self {
        self.text.push_str(sql);
        self
    }

    pub(super) fn bind<T>(&mut self, value: T) -> &mut Self
    where
        T: for<'q> sqlx::Encode<'q, sqlx::Any> + sqlx::Type<sqlx::Any> + Send,
    {
        self.bind_with(value, str::to_string)
    }

    /// Bind `value` and write `expression(its placeholder)`.
    pub(super) fn bind_with<T>(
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

    pub(super) async fn fetch_all(self, pool: &AnyPool) -> Result<Vec<AnyRow>> {
        Ok(sqlx::query_with(sqlx::AssertSqlSafe(self.text), self.args)
            .fetch_all(pool)
            .await?)
    }

    pub(super) async fn fetch_optional(self, pool: &AnyPool) -> Result<Option<AnyRow>> {
        Ok(sqlx::query_with(sqlx::AssertSqlSafe(self.text), self.args)
            .fetch_optional(pool)
            .await?)
    }
}

/// A transaction on either engine.
pub(super) type Tx<'a> = sqlx::Transaction<'a, sqlx::Any>;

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
            "SELECT (SELECT COUNT(*) FROM landmarks) AS landmarks, \
             (SELECT COUNT(*) FROM aspects) AS aspects, \
             (SELECT COUNT(*) FROM observations) AS observations, \
             (SELECT COUNT(*) FROM events) AS events",
        )
        .fetch_one(&self.pool)
        .await?;
        let c = Columns::keyed(&row, "counts", "*".to_string());
        Ok(Counts {
            landmarks: c.get("landmarks")?,
            aspects: c.get("aspects")?,
            observations: c.get("observations")?,
            events: c.get("events")?,
        })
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn postgres_urls_name_postgres_and_anything_else_a_sqlite_file() {
        for url in ["postgres://db/landmarks", "postgresql://u:p@h:5432/x"] {
            assert_eq!(engine_of(Path::new(url)), Engine::Postgres, "{url}");
        }
        for path in [
            "landmarks.db",
            "/var/lib/postgres/landmarks.db",
            "postgres.db",
            "postgres:/x",
            "",
        ] {
            assert_eq!(engine_of(Path::new(path)), Engine::Sqlite, "{path}");
        }
    }

    #[test]
    fn statements_number_their_placeholders_in_order() {
        let mut q = Sql::new("SELECT * FROM t WHERE a = ");
        q.bind(1_i64)
            .push(" AND lower(b) = ")
            .bind_with("x".to_string(), |p| format!("lower({p})"));
        assert_eq!(
            q.text,
            "SELECT * FROM t WHERE a = $1 AND lower(b) = lower($2)"
        );
        let q = super::super::columns::in_list("SELECT id FROM t WHERE id IN (", &["a", "b", "c"]);
        assert_eq!(q.text, "SELECT id FROM t WHERE id IN ($1, $2, $3)");
    }
}
