//! Pages of landmark summaries: filtered by provenance, label and update time,
//! ordered by any of the sort keys, paged by keyset (the last row's sort key and
//! id), so a page costs one index range scan however deep it is and stays correct
//! while rows are added (`migrations/sqlite/0004_listing.sql` has the indexes).

use super::columns::Columns;
use super::engine::{Engine, Sql};
use super::{Result, Store};
use crate::domain::{LandmarkSort, SortOrder};

/// A sort key's value in one row: where the next page starts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SortValue {
    Int(i64),
    Text(String),
}

/// What to list. Robot and sensor filters match when one aspect has both.
#[derive(Debug, Clone, Default)]
pub struct Listing<'a> {
    pub robot_id: Option<&'a str>,
    pub sensor_id: Option<&'a str>,
    /// A case-insensitive (ASCII) substring of the label.
    pub label_contains: Option<&'a str>,
    /// Bounds on the last update (Unix ms, inclusive).
    pub updated_since_ms: Option<i64>,
    pub updated_until_ms: Option<i64>,
    pub sort: LandmarkSort,
    pub order: SortOrder,
    /// Start after this row (its sort value and id).
    pub after: Option<(SortValue, &'a str)>,
    pub limit: u32,
}

/// A landmark as listings show it (no descriptor: listings never decode one).
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    pub id: String,
    pub label: String,
    pub aspect_count: i64,
    pub created_at_ms: i64,
    pub updated_at_ms: i64,
    /// Distinct robots and sensors of its aspects, sorted.
    pub robots: Vec<String>,
    pub sensors: Vec<String>,
}

impl SummaryRow {
    pub fn sort_value(&self, sort: LandmarkSort) -> SortValue {
        match sort {
            LandmarkSort::UpdatedAt => SortValue::Int(self.updated_at_ms),
            LandmarkSort::CreatedAt => SortValue::Int(self.created_at_ms),
            LandmarkSort::Label => SortValue::Text(self.label.clone()),
            LandmarkSort::Aspects => SortValue::Int(self.aspect_count),
        }
    }
}

/// The SQL expression a sort orders by (`column` may be a placeholder: the
/// keyset condition compares the bound value the same way); the label compares
/// without case, in the ORDER BY and in the keyset condition alike.
fn sort_key(engine: Engine, sort: LandmarkSort, column: &str) -> String {
    match sort {
        LandmarkSort::Label => engine.folded(column),
        _ => column.to_string(),
    }
}

fn sort_column(sort: LandmarkSort) -> &'static str {
    match sort {
        LandmarkSort::UpdatedAt => "l.updated_at",
        LandmarkSort::CreatedAt => "l.created_at",
        LandmarkSort::Label => "l.label",
        LandmarkSort::Aspects => "l.aspect_count",
    }
}

fn summary_columns(engine: Engine) -> String {
    format!(
        "SELECT l.id, l.label, l.aspect_count, l.created_at, l.updated_at, \
         (SELECT {} FROM aspects a WHERE a.landmark_id = l.id) AS robots, \
         (SELECT {} FROM aspects a WHERE a.landmark_id = l.id) AS sensors \
         FROM landmarks l",
        engine.joined_distinct("a.robot_id"),
        engine.joined_distinct("a.sensor_id"),
    )
}

/// The keyset bound `v` as a placeholder, folded like the sort key.
fn push_value(q: &mut Sql, engine: Engine, sort: LandmarkSort, v: &SortValue) {
    let fold = |placeholder: &str| sort_key(engine, sort, placeholder);
    match v {
        SortValue::Int(i) => q.bind_with(*i, fold),
        SortValue::Text(t) => q.bind_with(t.clone(), fold),
    };
}

/// Ids are `[A-Za-z0-9-_.:@/]` (registry validation), so a comma separates them.
fn id_list(joined: Option<String>) -> Vec<String> {
    let mut ids: Vec<String> = joined
        .unwrap_or_default()
        .split(',')
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect();
    ids.sort();
    ids
}

fn summary_from_row(row: &sqlx::any::AnyRow) -> Result<SummaryRow> {
    let c = Columns::new(row, "landmarks", "id")?;
    Ok(SummaryRow {
        label: c.get("label")?,
        aspect_count: c.get("aspect_count")?,
        created_at_ms: c.get("created_at")?,
        updated_at_ms: c.get("updated_at")?,
        robots: id_list(c.get("robots")?),
        sensors: id_list(c.get("sensors")?),
        id: c.id,
    })
}

impl Store {
    /// One page of summaries (`limit` rows at most).
    pub async fn list_summaries(&self, l: &Listing<'_>) -> Result<Vec<SummaryRow>> {
        let engine = self.engine;
        let mut q = Sql::new(&summary_columns(engine));
        q.push(" WHERE 1 = 1");
        if l.robot_id.is_some() || l.sensor_id.is_some() {
            q.push(" AND EXISTS (SELECT 1 FROM aspects a WHERE a.landmark_id = l.id");
            if let Some(robot) = l.robot_id {
                q.push(" AND a.robot_id = ").bind(robot.to_string());
            }
            if let Some(sensor) = l.sensor_id {
                q.push(" AND a.sensor_id = ").bind(sensor.to_string());
            }
            q.push(")");
        }
        if let Some(needle) = l.label_contains {
            // lower() folds ASCII only (SQLite; PostgreSQL under the C collation
            // the schema gives labels): fold the needle the same way.
            q.push(&format!(" AND {}(lower(l.label), ", engine.position_fn()))
                .bind(needle.to_ascii_lowercase())
                .push(") > 0");
        }
        if let Some(since) = l.updated_since_ms {
            q.push(" AND l.updated_at >= ").bind(since);
        }
        if let Some(until) = l.updated_until_ms {
            q.push(" AND l.updated_at <= ").bind(until);
        }
        let key = sort_key(engine, l.sort, sort_column(l.sort));
        let (beyond, direction) = match l.order {
            SortOrder::Asc => (">", "ASC"),
            SortOrder::Desc => ("<", "DESC"),
        };
        if let Some((value, id)) = &l.after {
            q.push(&format!(" AND ({key} {beyond} "));
            push_value(&mut q, engine, l.sort, value);
            q.push(&format!(" OR ({key} = "));
            push_value(&mut q, engine, l.sort, value);
            q.push(&format!(" AND l.id {beyond} "))
                .bind(id.to_string())
                .push("))");
        }
        q.push(&format!(
            " ORDER BY {key} {direction}, l.id {direction} LIMIT "
        ))
        .bind(i64::from(l.limit));
        let rows = q.fetch_all(&self.pool).await?;
        rows.iter().map(summary_from_row).collect()
    }

    /// The summary of one landmark, if it exists.
    pub async fn summary(&self, id: &str) -> Result<Option<SummaryRow>> {
        let mut q = Sql::new(&summary_columns(self.engine));
        q.push(" WHERE l.id = ").bind(id.to_string());
        let row = q.fetch_optional(&self.pool).await?;
        row.as_ref().map(summary_from_row).transpose()
    }
}
