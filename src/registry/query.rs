//! The read path of recognition: top-k queries with yaw (and the optional origin
//! search), pairwise comparison, and the similarity matrix.

use std::sync::Arc;

use crate::domain;
use crate::spatiogram::screened::scoring;
use crate::spatiogram::{
    screened_top_k, Candidate, Measure, OriginSearchParams, Prepared, QueryPlan, ScreenedParams,
    SimilarityParams, Spatiogram, TopKParams, YawSearch,
};
use crate::vision::Recipe;

use super::error::{RegistryError, Result};
use super::index::IndexEntry;
use super::types::*;
use super::validate::parse_named;
use super::{blocking, Registry};

/// Largest similarity matrix the service computes (N² yaw searches).
pub const MAX_MATRIX_LANDMARKS: usize = 50;

/// Which indexed landmarks a search considers, besides its filter.
enum Scope {
    All,
    One(String),
    /// Those within `radius_m` of `at` on the map, or without a map position.
    Near {
        at: [f64; 2],
        radius_m: f64,
    },
}

impl Scope {
    fn admits(&self, e: &IndexEntry) -> bool {
        match self {
            Scope::All => true,
            Scope::One(id) => *e.id == **id,
            Scope::Near { at, radius_m } => e
                .position
                .is_none_or(|p| (p[0] - at[0]).hypot(p[1] - at[1]) <= *radius_m),
        }
    }
}

/// A match's yaw and how sure it is: what fusing a view of unknown yaw stores.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Estimate {
    pub similarity: f64,
    pub yaw_deg: f64,
    /// How much the best peak beats the best one ≥ 30° away (SPEC §6).
    pub confidence: f64,
}

impl Estimate {
    fn of<Id>(m: &crate::spatiogram::Match<Id>) -> Self {
        let (yaw_deg, confidence) = m
            .yaw
            .as_ref()
            .map_or((0.0, 0.0), |y| (y.best.yaw_deg(), y.confidence));
        Self {
            similarity: m.similarity,
            yaw_deg,
            confidence,
        }
    }
}

/// A search's matches, and whether they are proven equal to exhaustive search.
struct Found {
    matches: Vec<(Arc<IndexEntry>, crate::spatiogram::Match<u32>)>,
    exact: bool,
}

impl Registry {
    /// The two best landmarks for an aspect of unknown identity (`mode: auto`),
    /// with their yaw estimates: the default query's search, over the landmarks
    /// within `near` (map position, metres) or without a position when given.
    pub(super) async fn auto_candidates(
        &self,
        spatiogram: &Spatiogram,
        near: Option<([f64; 2], f64)>,
    ) -> Result<Vec<(Arc<IndexEntry>, Estimate)>> {
        let scope = match near {
            Some((at, radius_m)) => Scope::Near { at, radius_m },
            None => Scope::All,
        };
        self.estimates(spatiogram, 2, scope).await
    }

    /// The yaw a query of `spatiogram` would answer for landmark `id` as indexed
    /// now (the same search, origin included, on that landmark alone); `None`
    /// when it is not indexed (deleted meanwhile).
    pub(super) async fn estimate_against(
        &self,
        spatiogram: &Spatiogram,
        id: &str,
    ) -> Result<Option<Estimate>> {
        let found = self
            .estimates(spatiogram, 1, Scope::One(id.to_string()))
            .await?;
        Ok(found.first().map(|(_, e)| *e))
    }

    /// The `k` best landmarks in `scope` by the default query's search (yaw and,
    /// when configured, origin search), with their estimates.
    async fn estimates(
        &self,
        spatiogram: &Spatiogram,
        k: usize,
        scope: Scope,
    ) -> Result<Vec<(Arc<IndexEntry>, Estimate)>> {
        let params = TopKParams {
            k,
            similarity: self.config.similarity,
            yaw: Some(self.config.yaw),
            min_similarity: None,
        };
        let found = self
            .search(
                spatiogram.clone(),
                QueryFilter::default(),
                None,
                None,
                params,
                self.config
                    .query_origin_search
                    .then_some(self.config.origin_search),
                false,
                scope,
            )
            .await?;
        Ok(found
            .matches
            .into_iter()
            .map(|(entry, m)| (entry, Estimate::of(&m)))
            .collect())
    }

    /// [`Registry::estimate_against`] for an entry not yet committed (its
    /// compiled parts), as the search scores a candidate.
    pub(super) fn estimate_against_compiled(
        &self,
        spatiogram: &Spatiogram,
        entry: &super::index::Compiled,
    ) -> Result<Estimate> {
        let plan = QueryPlan::new(
            spatiogram,
            scoring(
                Some(self.config.yaw),
                self.config
                    .query_origin_search
                    .then_some(self.config.origin_search),
            ),
            self.config.similarity,
            &super::index::screen_params(),
        )?
        .with_yaw_channels(self.config.yaw_cue.channels(spatiogram.scheme()));
        let (stand_in, full) = entry.parts();
        let full = Arc::new(full.clone());
        let found =
            crate::spatiogram::screened::exhaustive(&plan, &[(0u32, stand_in, &full)], 1, None)?;
        let (m, _) = found.first().ok_or_else(|| {
            RegistryError::invalid(
                "spatiogram",
                "cannot be compared with the entry (another scheme)",
            )
        })?;
        Ok(Estimate::of(m))
    }

    /// The screened top-k over the index entries passing `filter` (off the
    /// runtime, under a read lock); with `exact`, proven equal to exhaustive search.
    #[allow(clippy::too_many_arguments)]
    async fn search(
        &self,
        query: Spatiogram,
        filter: QueryFilter,
        since: Option<i64>,
        until: Option<i64>,
        params: TopKParams,
        origin_search: Option<OriginSearchParams>,
        exact: bool,
        scope: Scope,
    ) -> Result<Found> {
        let index = self.index.clone().read_owned().await;
        let (cue, similarity) = (self.config.yaw_cue, params.similarity);
        let depth = ScreenedParams {
            k: params.k,
            min_similarity: params.min_similarity,
            exact,
            ..self.config.screened
        };
        let limit = self.config.query_deadline;
        let deadline = tokio::time::Instant::now() + limit;
        let past_deadline = move || {
            RegistryError::DeadlineExceeded(format!(
                "the query ran past its deadline of {:.0} s (limits.query_deadline_secs) and was \
                 stopped; narrow it (a filter, a smaller k, no exact) or raise the limit",
                limit.as_secs_f64()
            ))
        };
        let Ok(_turn) = tokio::time::timeout_at(deadline, self.query_turns.acquire()).await else {
            return Err(past_deadline());
        };
        let deadline = deadline.into_std();
        let (store, runtime) = (self.store.clone(), tokio::runtime::Handle::current());
        blocking(move || {
            let resolved = index.resolve(&filter, since, until);
            let entries: Vec<&Arc<IndexEntry>> = index
                .candidates(&resolved)
                .filter(|e| scope.admits(e))
                .collect();
            let candidates: Vec<Candidate<'_, u32>> = entries
                .iter()
                .enumerate()
                .map(|(i, e)| Candidate {
                    id: i as u32,
                    slot: e.slot,
                    stand_in: &e.stand_in,
                })
                .collect();
            // The yaw from the cue's channels at the origin the search found; the
            // similarity that ranked the match keeps every channel.
            let plan = QueryPlan::new(
                &query,
                scoring(params.yaw, origin_search),
                similarity,
                &super::index::screen_params(),
            )?
            .with_yaw_channels(cue.channels(query.scheme()));
            let mut stale = false;
            let mut failure = None;
            let screened = screened_top_k(&plan, &candidates, index.screens(), &depth, |ids| {
                // the search asks for each batch it scores: the place to stop it
                if std::time::Instant::now() >= deadline {
                    let e = past_deadline();
                    let reason = e.to_string();
                    failure = Some(e);
                    return Err(crate::spatiogram::SpatiogramError::invalid(
                        "deadline", reason,
                    ));
                }
                let wanted: Vec<&IndexEntry> =
                    ids.iter().map(|&i| &**entries[i as usize]).collect();
                let loaded = index.load_fulls(&wanted, |missing| {
                    // a blocking thread may wait on the runtime
                    Ok(runtime.block_on(store.descriptors(missing))?)
                });
                match loaded {
                    Ok(l) => {
                        stale |= l.stale;
                        Ok(l.fulls)
                    }
                    Err(e) => {
                        let reason = e.to_string();
                        failure = Some(e);
                        Err(crate::spatiogram::SpatiogramError::invalid("store", reason))
                    }
                }
            });
            if let Some(e) = failure {
                return Err(e);
            }
            let screened = screened?;
            let matches = screened
                .matches
                .into_iter()
                .map(|found| (Arc::clone(entries[found.found.id as usize]), found.found))
                .collect();
            Ok(Found {
                matches,
                // a descriptor newer than its screen: the proof does not cover it
                exact: screened.exact && !stale,
            })
        })
        .await
    }

    pub async fn query(&self, req: QueryRequest) -> Result<QueryResult> {
        // checked before any frame is processed; the default waits for the recipe
        let requested_measure: Option<Measure> = match req.measure.as_deref() {
            Some(name) => Some(parse_named("measure", Some(name), Measure::default())?),
            None => None,
        };
        let k = req.k.unwrap_or(self.config.default_k);
        if k == 0 || k > self.config.max_k {
            return Err(RegistryError::invalid(
                "k",
                format!("must be in 1..={}", self.config.max_k),
            ));
        }
        let parse = |field: &str, v: &Option<String>| -> Result<Option<i64>> {
            v.as_deref()
                .map(|s| {
                    domain::parse_time(s).ok_or_else(|| {
                        RegistryError::invalid(field, format!("{s:?} is not an RFC 3339 time"))
                    })
                })
                .transpose()
        };
        if let Some(v) = req.min_similarity {
            if !(0.0..=1.0).contains(&v) {
                return Err(RegistryError::invalid(
                    "min_similarity",
                    format!("must be in [0, 1], got {v}"),
                ));
            }
        }
        let since = parse("filter.since", &req.filter.since)?;
        let until = parse("filter.until", &req.filter.until)?;
        if let Some(r) = req.filter.region {
            let ok = [r.min_x, r.min_y, r.max_x, r.max_y]
                .iter()
                .all(|v| v.is_finite())
                && r.min_x <= r.max_x
                && r.min_y <= r.max_y;
            if !ok {
                return Err(RegistryError::invalid(
                    "filter.region",
                    "needs finite min ≤ max on both axes",
                ));
            }
        }
        // A frame in another recipe than the server's gets that recipe's search.
        let mut origin_default = self.config.query_origin_search;
        let mut measure_default = self.config.similarity.measure;
        let (spatiogram, warnings) = match req.probe {
            Probe::Spatiogram(s) => {
                self.check_limits("spatiogram", &s)?;
                (s, Vec::new())
            }
            Probe::Frame(frame) => {
                let recipe: Recipe = parse_named(
                    "frame.params.recipe",
                    frame.params.recipe.as_deref(),
                    self.config.recipe,
                )?;
                if recipe != self.config.recipe {
                    origin_default = recipe.query_origin_search();
                    measure_default = recipe.measure();
                }
                // the frame is processed; its room is not needed for the search
                let (processed, _) = self.frame_spatiogram(*frame, None).await?;
                (processed.spatiogram, processed.warnings)
            }
        };
        let measure = requested_measure.unwrap_or(measure_default);
        let estimate_yaw = req.estimate_yaw.unwrap_or(true);
        let params = TopKParams {
            k: k as usize,
            similarity: SimilarityParams {
                measure,
                ..self.config.similarity
            },
            yaw: estimate_yaw.then_some(self.config.yaw),
            min_similarity: req.min_similarity,
        };
        // The configured default applies to yaw searches; asking for an origin
        // search without a yaw search is a contradiction.
        let origin_search = (req.origin_search.unwrap_or(origin_default) && estimate_yaw)
            .then_some(self.config.origin_search);
        if req.origin_search == Some(true) && !estimate_yaw {
            return Err(RegistryError::invalid(
                "origin_search",
                "searches the origin with the yaw: needs estimate_yaw",
            ));
        }
        let found = self
            .search(
                spatiogram,
                req.filter,
                since,
                until,
                params,
                origin_search,
                req.exact.unwrap_or(false),
                Scope::All,
            )
            .await?;
        let matches = found
            .matches
            .into_iter()
            .map(|(entry, m)| Match {
                landmark_id: entry.id.to_string(),
                label: entry.label.clone(),
                similarity: m.similarity,
                yaw_deg: m.yaw.as_ref().map(|y| y.best.yaw_deg()),
                yaw_confidence: m.yaw.as_ref().map(|y| y.confidence),
                runner_up_yaw_deg: m
                    .yaw
                    .as_ref()
                    .and_then(|y| y.runner_up.map(|p| p.yaw_deg())),
                yaw_ambiguous: m
                    .yaw
                    .as_ref()
                    .map(|y| y.confidence < self.config.yaw_ambiguous_below),
            })
            .collect();
        Ok(QueryResult {
            matches,
            measure,
            exact: found.exact,
            warnings,
        })
    }

    async fn resolve_ref(&self, field: &str, r: SpatiogramRef) -> Result<Spatiogram> {
        match r {
            SpatiogramRef::Spatiogram(s) => {
                self.check_limits(field, &s)?;
                Ok(s)
            }
            SpatiogramRef::Landmark(id) => {
                let row = self
                    .stored_landmark(&format!("{field}.landmark_id"), &id)
                    .await?;
                Ok(row.descriptor)
            }
        }
    }

    pub async fn compare(&self, req: CompareRequest) -> Result<CompareResult> {
        let a = self.resolve_ref("a", req.a).await?;
        let b = self.resolve_ref("b", req.b).await?;
        a.scheme().ensure_same(b.scheme())?;
        let estimate = req.estimate_yaw.unwrap_or(true);
        let (sim, yaw_params) = (self.config.similarity, self.config.yaw);
        blocking(move || {
            let (pa, pb) = (Prepared::new(&a), Prepared::new(&b));
            let (yaw, curve) = if estimate {
                let e = YawSearch::new(&pa, yaw_params)?.search(&pb, sim, true);
                let curve = e
                    .curve
                    .iter()
                    .map(|p| (p.yaw_deg(), p.similarity))
                    .collect();
                (e.best.yaw, curve)
            } else {
                (0.0, Vec::new())
            };
            let at = |measure| pa.similarity_at(&pb, yaw, SimilarityParams { measure, ..sim });
            Ok(CompareResult {
                similarity: at(Measure::Raw),
                normalized_similarity: at(Measure::Normalized),
                colour_weighted_similarity: at(Measure::ColourWeighted),
                yaw_deg: yaw.to_degrees(),
                measure: sim.measure,
                curve,
            })
        })
        .await
    }

    /// Pairwise similarity of landmarks (row = query, column = entry), at the best
    /// yaw unless `estimate_yaw` is false; the diagonal is each entry against itself.
    pub async fn similarity_matrix(
        &self,
        ids: &[String],
        estimate_yaw: Option<bool>,
    ) -> Result<SimilarityMatrix> {
        if ids.is_empty() || ids.len() > MAX_MATRIX_LANDMARKS {
            return Err(RegistryError::invalid(
                "landmark_ids",
                format!("give 1..={MAX_MATRIX_LANDMARKS} landmark ids"),
            ));
        }
        let mut rows = Vec::with_capacity(ids.len());
        for (i, id) in ids.iter().enumerate() {
            rows.push(
                self.stored_landmark(&format!("landmark_ids[{i}]"), id)
                    .await?,
            );
        }
        let first = rows[0].descriptor.scheme().clone();
        for r in &rows {
            first.ensure_same(r.descriptor.scheme())?;
        }
        let mut summaries = Vec::with_capacity(rows.len());
        for row in &rows {
            summaries.push(self.summarize(row).await?);
        }
        let (sim, yaw) = (self.config.similarity, self.config.yaw);
        let estimate = estimate_yaw.unwrap_or(true);
        let values = blocking(move || {
            use rayon::prelude::*;
            let prepared: Vec<Prepared> =
                rows.iter().map(|r| Prepared::new(&r.descriptor)).collect();
            prepared
                .par_iter()
                .map(|q| {
                    let search = YawSearch::new(q, yaw)?;
                    Ok(prepared
                        .iter()
                        .map(|e| {
                            if estimate {
                                search.search(e, sim, false).best.similarity
                            } else {
                                q.similarity(e, sim)
                            }
                        })
                        .collect())
                })
                .collect::<Result<Vec<Vec<f64>>>>()
        })
        .await?;
        Ok(SimilarityMatrix {
            landmarks: summaries,
            values,
            measure: sim.measure,
        })
    }
}
