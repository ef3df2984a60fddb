//! Reads of stored records: landmarks (one, or a filtered and sorted page) and
//! their aspects.

use crate::domain::{self, LandmarkSort, SortOrder};
use crate::store::{AspectRow, LandmarkRow, Listing, SortValue, SummaryRow};

use super::error::{RegistryError, Result};
use super::types::*;
use super::validate::{parse_named, validate_id, validate_label};
use super::Registry;

fn summary_of(row: SummaryRow) -> LandmarkSummary {
    LandmarkSummary {
        landmark_id: row.id,
        label: row.label,
        aspects: row.aspect_count as u32,
        created_at_ms: row.created_at_ms,
        updated_at_ms: row.updated_at_ms,
        robots: row.robots,
        sensors: row.sensors,
    }
}

impl Registry {
    /// A stored landmark's summary (with the robots and sensors of its aspects).
    pub(super) async fn summarize(&self, row: &LandmarkRow) -> Result<LandmarkSummary> {
        let found = self.store.summary(&row.id).await?;
        // deleted since `row` was read: what `row` says, without provenance
        Ok(found.map(summary_of).unwrap_or_else(|| LandmarkSummary {
            landmark_id: row.id.clone(),
            label: row.label.clone(),
            aspects: row.aspect_count as u32,
            created_at_ms: row.created_at_ms,
            updated_at_ms: row.updated_at_ms,
            robots: Vec::new(),
            sensors: Vec::new(),
        }))
    }

    /// A landmark's detail from its row.
    pub(super) async fn detail(&self, row: LandmarkRow) -> Result<LandmarkDetail> {
        Ok(LandmarkDetail {
            summary: self.summarize(&row).await?,
            version: row.version,
            entry_aspects: row.entry_aspects as u32,
            created_at_ms: row.created_at_ms,
            position: row.position,
            spatiogram: row.descriptor,
        })
    }

    pub async fn get_landmark(&self, id: &str) -> Result<LandmarkDetail> {
        let row = self.stored_landmark("landmark_id", id).await?;
        self.detail(row).await
    }

    pub(super) fn page_limit(&self, limit: Option<u32>) -> Result<u32> {
        let limit = limit.unwrap_or(self.config.default_page);
        if limit == 0 || limit > self.config.max_page {
            return Err(RegistryError::invalid(
                "limit",
                format!("must be in 1..={}", self.config.max_page),
            ));
        }
        Ok(limit)
    }

    pub(super) fn cursor(cursor: &Option<String>) -> Result<Option<&str>> {
        match cursor.as_deref() {
            None | Some("") => Ok(None),
            Some(c) => {
                validate_id("cursor", c)?;
                Ok(Some(c))
            }
        }
    }

    /// A page of landmarks, filtered and sorted as asked; every field is checked
    /// and named when wrong.
    pub async fn list_landmarks(&self, req: ListLandmarksRequest) -> Result<Page<LandmarkSummary>> {
        let limit = self.page_limit(req.limit)?;
        let sort = parse_named("sort", req.sort.as_deref(), LandmarkSort::default())?;
        let order = parse_named("order", req.order.as_deref(), SortOrder::default())?;
        let id_filter = |field: &str, v: &Option<String>| -> Result<Option<String>> {
            match v.as_deref() {
                None | Some("") => Ok(None),
                Some(id) => validate_id(field, id).map(|()| Some(id.to_string())),
            }
        };
        let robot_id = id_filter("robot_id", &req.robot_id)?;
        let sensor_id = id_filter("sensor_id", &req.sensor_id)?;
        let label = req.label.as_deref().filter(|l| !l.is_empty());
        if let Some(l) = label {
            validate_label(l)?;
        }
        let time = |field: &str, v: &Option<String>| -> Result<Option<i64>> {
            match v.as_deref() {
                None | Some("") => Ok(None),
                Some(t) => domain::parse_time(t).map(Some).ok_or_else(|| {
                    RegistryError::invalid(field, format!("{t:?} is not an RFC 3339 time"))
                }),
            }
        };
        let since = time("since", &req.since)?;
        let until = time("until", &req.until)?;
        if let (Some(s), Some(u)) = (since, until) {
            if u < s {
                return Err(RegistryError::invalid("until", "is before since"));
            }
        }
        let after = match req.cursor.as_deref() {
            None | Some("") => None,
            Some(c) => Some(ListCursor::decode(c, sort, order)?),
        };
        let rows = self
            .store
            .list_summaries(&Listing {
                robot_id: robot_id.as_deref(),
                sensor_id: sensor_id.as_deref(),
                label_contains: label,
                updated_since_ms: since,
                updated_until_ms: until,
                sort,
                order,
                after: after.as_ref().map(|c| (c.value.clone(), c.id.as_str())),
                limit: limit + 1,
            })
            .await?;
        let cursor_of = |row: &SummaryRow| {
            ListCursor {
                sort,
                order,
                value: row.sort_value(sort),
                id: row.id.clone(),
            }
            .encode()
        };
        let page = paged(rows, limit, cursor_of);
        Ok(Page {
            items: page.items.into_iter().map(summary_of).collect(),
            next_cursor: page.next_cursor,
        })
    }

    /// One aspect of a landmark, with its own spatiogram (in its view frame).
    pub async fn get_aspect(&self, landmark_id: &str, aspect_id: &str) -> Result<AspectRow> {
        self.stored_landmark("landmark_id", landmark_id).await?;
        validate_id("aspect_id", aspect_id)?;
        self.store
            .aspect(landmark_id, aspect_id)
            .await?
            .ok_or_else(|| RegistryError::NotFound {
                what: "aspect",
                id: aspect_id.to_string(),
            })
    }

    pub async fn list_aspects(
        &self,
        landmark_id: &str,
        limit: Option<u32>,
        cursor: Option<String>,
    ) -> Result<Page<AspectInfo>> {
        let limit = self.page_limit(limit)?;
        self.stored_landmark("landmark_id", landmark_id).await?;
        let rows = self
            .store
            .list_aspects(landmark_id, limit + 1, Self::cursor(&cursor)?)
            .await?;
        Ok(paged(rows, limit, |a| a.id.clone()))
    }
}

/// Cut a `limit + 1` fetch into a page and the cursor of the next one.
pub(super) fn paged<T>(mut items: Vec<T>, limit: u32, key: impl Fn(&T) -> String) -> Page<T> {
    let more = items.len() > limit as usize;
    items.truncate(limit as usize);
    let next_cursor = if more { items.last().map(key) } else { None };
    Page { items, next_cursor }
}

/// Where the next page of a listing starts: the last row's sort key and id, with
/// the sort it belongs to. Opaque to clients: hex of a small JSON array.
#[derive(Debug, Clone, PartialEq)]
struct ListCursor {
    sort: LandmarkSort,
    order: SortOrder,
    value: SortValue,
    id: String,
}

impl ListCursor {
    fn encode(&self) -> String {
        let value = match &self.value {
            SortValue::Int(i) => serde_json::Value::from(*i),
            SortValue::Text(t) => serde_json::Value::from(t.as_str()),
        };
        let json = serde_json::json!([self.sort.as_str(), self.order.as_str(), value, self.id]);
        json.to_string()
            .bytes()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    fn decode(cursor: &str, sort: LandmarkSort, order: SortOrder) -> Result<ListCursor> {
        let bad = || {
            RegistryError::invalid(
                "cursor",
                "is not a next_cursor of this listing (start again without one)",
            )
        };
        if !cursor.len().is_multiple_of(2) || cursor.len() > 4096 {
            return Err(bad());
        }
        let bytes = (0..cursor.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(cursor.get(i..i + 2)?, 16).ok())
            .collect::<Option<Vec<u8>>>()
            .ok_or_else(bad)?;
        let (s, o, value, id): (String, String, serde_json::Value, String) =
            serde_json::from_slice(&bytes).map_err(|_| bad())?;
        if (s.as_str(), o.as_str()) != (sort.as_str(), order.as_str()) {
            return Err(RegistryError::invalid(
                "cursor",
                format!(
                    "belongs to sort={s} order={o}, not sort={sort} order={order} (start again without a cursor)"
                ),
            ));
        }
        validate_id("cursor", &id).map_err(|_| bad())?;
        let value = match (sort, value) {
            (LandmarkSort::Label, serde_json::Value::String(t)) => SortValue::Text(t),
            (LandmarkSort::Label, _) => return Err(bad()),
            (_, v) => SortValue::Int(v.as_i64().ok_or_else(bad)?),
        };
        Ok(ListCursor {
            sort,
            order,
            value,
            id,
        })
    }
}
