//! Typed column reads that report a foreign or damaged database as
//! [`StoreError::Corrupt`] naming table, row and column, never a panic; and the
//! small statement helpers every table shares (`IN` lists, unique violations).

use sqlx::any::AnyRow;
use sqlx::Row;

use super::engine::Sql;
use super::{Result, StoreError};

fn corrupt(table: &'static str, id: &str, reason: impl Into<String>) -> StoreError {
    StoreError::Corrupt {
        table,
        id: id.to_string(),
        reason: reason.into(),
    }
}

/// Typed column reads that report a foreign or damaged database as
/// [`StoreError::Corrupt`] (naming table, row and column) instead of panicking.
pub(super) struct Columns<'r> {
    row: &'r AnyRow,
    table: &'static str,
    pub(super) id: String,
}

impl<'r> Columns<'r> {
    /// A reader for `row` of `table`, identified in errors by its `key` column.
    pub(super) fn new(row: &'r AnyRow, table: &'static str, key: &str) -> Result<Self> {
        let id = match row.try_get::<String, _>(key) {
            Ok(id) => id,
            Err(e) => return Err(corrupt(table, "?", format!("column {key}: {e}"))),
        };
        Ok(Self { row, table, id })
    }

    /// A reader for a row keyed by an integer column (events, by sequence), and
    /// that key.
    pub(super) fn numbered(row: &'r AnyRow, table: &'static str, key: &str) -> Result<(Self, i64)> {
        let n: i64 = Self::keyed(row, table, "?".to_string()).get(key)?;
        Ok((Self::keyed(row, table, n.to_string()), n))
    }

    /// A reader for a row already identified by `id` (or `*` for an aggregate).
    pub(super) fn keyed(row: &'r AnyRow, table: &'static str, id: String) -> Self {
        Self { row, table, id }
    }

    pub(super) fn get<T>(&self, column: &str) -> Result<T>
    where
        T: sqlx::Decode<'r, sqlx::Any> + sqlx::Type<sqlx::Any>,
    {
        self.row
            .try_get(column)
            .map_err(|e| corrupt(self.table, &self.id, format!("column {column}: {e}")))
    }

    pub(super) fn corrupt(&self, reason: impl Into<String>) -> StoreError {
        corrupt(self.table, &self.id, reason)
    }

    /// The landmark's map position: all three coordinates, or none.
    pub(super) fn map_position(&self) -> Result<Option<[f64; 3]>> {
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
}

/// `head` (ending in `IN (`) followed by `ids` as bound parameters and `)`.
pub(super) fn in_list(head: &'static str, ids: &[&str]) -> Sql {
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
pub(super) fn unique_as(
    duplicate: impl FnOnce() -> StoreError,
) -> impl FnOnce(sqlx::Error) -> StoreError {
    move |e| {
        if is_unique_violation(&e) {
            duplicate()
        } else {
            e.into()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::Store;

    /// One row of `select` (literal columns) from a fresh SQLite store.
    async fn row(select: &str) -> AnyRow {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("t.db")).await.unwrap();
        let row = sqlx::query(sqlx::AssertSqlSafe(select.to_string()))
            .fetch_one(&store.pool)
            .await
            .unwrap();
        store.close().await;
        row
    }

    fn corrupt_parts(e: StoreError) -> (&'static str, String, String) {
        match e {
            StoreError::Corrupt { table, id, reason } => (table, id, reason),
            other => panic!("not a corrupt row: {other:?}"),
        }
    }

    #[tokio::test]
    async fn a_damaged_column_names_table_row_and_column() {
        let row = row("SELECT 'lm-1' AS id, 'seven' AS version, 3 AS aspect_count").await;
        let c = Columns::new(&row, "landmarks", "id").unwrap();
        assert_eq!(c.id, "lm-1");
        assert_eq!(c.get::<i64>("aspect_count").unwrap(), 3);
        let (table, id, reason) = corrupt_parts(c.get::<i64>("version").unwrap_err());
        assert_eq!((table, id.as_str()), ("landmarks", "lm-1"));
        assert!(reason.starts_with("column version: "), "{reason}");
        let missing = c.get::<i64>("label").unwrap_err().to_string();
        assert!(
            missing.starts_with("corrupt row landmarks/lm-1: column label: "),
            "{missing}"
        );
    }

    #[tokio::test]
    async fn a_row_whose_key_does_not_read_is_named_by_its_table() {
        let row = row("SELECT 7 AS id, 'nine' AS seq, 'x' AS kind").await;
        let Err(e) = Columns::new(&row, "sensors", "id") else {
            panic!("an integer key read as text");
        };
        let (table, id, reason) = corrupt_parts(e);
        assert_eq!((table, id.as_str()), ("sensors", "?"));
        assert!(reason.starts_with("column id: "), "{reason}");
        let Err(e) = Columns::numbered(&row, "events", "seq") else {
            panic!("a text sequence read as a number");
        };
        let (table, id, reason) = corrupt_parts(e);
        assert_eq!((table, id.as_str()), ("events", "?"));
        assert!(reason.starts_with("column seq: "), "{reason}");
    }

    #[tokio::test]
    async fn a_numbered_row_is_named_by_its_number() {
        let row = row("SELECT 42 AS seq, 'x' AS at").await;
        let (c, seq) = Columns::numbered(&row, "events", "seq").unwrap();
        assert_eq!(seq, 42);
        let (table, id, reason) = corrupt_parts(c.get::<i64>("at").unwrap_err());
        assert_eq!((table, id.as_str()), ("events", "42"));
        assert!(reason.starts_with("column at: "), "{reason}");
        let (_, _, reason) = corrupt_parts(c.corrupt("kind"));
        assert_eq!(reason, "kind");
    }
}
