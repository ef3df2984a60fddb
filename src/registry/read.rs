//! Reads of stored records: landmarks (one, or a page) and their aspects.

use crate::store::LandmarkRow;

use super::error::{RegistryError, Result};
use super::types::*;
use super::validate::validate_id;
use super::Registry;

impl Registry {
    pub(super) fn summary(row: &LandmarkRow) -> LandmarkSummary {
        LandmarkSummary {
            landmark_id: row.id.clone(),
            label: row.label.clone(),
            aspects: row.aspect_count as u32,
            updated_at_ms: row.updated_at_ms,
        }
    }

    pub async fn get_landmark(&self, id: &str) -> Result<LandmarkDetail> {
        let row = self.stored_landmark("landmark_id", id).await?;
        Ok(LandmarkDetail {
            summary: Self::summary(&row),
            version: row.version,
            created_at_ms: row.created_at_ms,
            position: row.position,
            spatiogram: row.descriptor,
        })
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

    pub async fn list_landmarks(
        &self,
        limit: Option<u32>,
        cursor: Option<String>,
    ) -> Result<Page<LandmarkSummary>> {
        let limit = self.page_limit(limit)?;
        let rows = self
            .store
            .list_landmarks(limit + 1, Self::cursor(&cursor)?)
            .await?;
        Ok(paged(
            rows.iter().map(Self::summary).collect(),
            limit,
            |s| s.landmark_id.clone(),
        ))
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
