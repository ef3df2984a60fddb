//! Top-k search over many stored spatiograms, with orientation (SPEC §5–6).
//!
//! Exact with respect to running the same yaw search on every candidate: a
//! candidate is skipped only when a rotation-free upper bound on anything its
//! yaw search could return is strictly below the current k-th best score.
//!
//! Cost model: every candidate gets the O(bins) Cauchy–Schwarz bound; candidates
//! are then visited in decreasing bound order by every worker thread (a shared
//! counter, a shared threshold), and only those whose tighter pairwise bound
//! still reaches the threshold pay for a full yaw search. The threshold is the
//! k-th score so far, or the caller's `min_similarity` if that is higher.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use super::error::{Result, SpatiogramError};
use super::orientation::{YawEstimate, YawSearch, YawSearchParams};
use super::similarity::{Prepared, SimilarityParams};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopKParams {
    pub k: usize,
    pub similarity: SimilarityParams,
    /// `Some`: estimate each match's yaw and rank by the similarity there;
    /// `None`: compare as given (yaw 0).
    pub yaw: Option<YawSearchParams>,
    /// Return only matches at or above this similarity (fewer than k if need be).
    /// Exact like the rest, and much faster when it is above the k-th score: it is
    /// the pruning threshold from the start.
    pub min_similarity: Option<f64>,
}

impl Default for TopKParams {
    fn default() -> Self {
        Self {
            k: 10,
            similarity: SimilarityParams::default(),
            yaw: Some(YawSearchParams::default()),
            min_similarity: None,
        }
    }
}

/// The similarity a candidate must reach to be returned (`min_similarity`, checked).
pub(crate) fn similarity_floor(min_similarity: Option<f64>) -> Result<f64> {
    match min_similarity {
        None => Ok(f64::NEG_INFINITY),
        Some(v) if v.is_finite() => Ok(v),
        Some(_) => Err(SpatiogramError::invalid("min_similarity", "must be finite")),
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Match<Id> {
    pub id: Id,
    pub similarity: f64,
    pub yaw: Option<YawEstimate>,
}

/// What a search did, for metrics and benchmarks. In a parallel search the split
/// between the pruned and evaluated counts depends on timing (the threshold is
/// shared); the matches do not.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SearchStats {
    pub candidates: usize,
    /// Candidates of another binning scheme, which are not comparable and not scored.
    pub other_scheme: usize,
    /// Skipped without touching their components (their Cauchy–Schwarz bound, and
    /// every later one in bound order, is below the threshold).
    pub pruned_by_order: usize,
    pub pruned_by_pair_bound: usize,
    /// Candidates that got a full evaluation.
    pub evaluated: usize,
}

/// Below this many candidates the search runs on the calling thread.
pub(crate) const PARALLEL_MIN: usize = 64;

struct Scorer {
    grid: Option<YawSearch>,
    query: Prepared,
    params: TopKParams,
}

impl Scorer {
    fn new(query: &Prepared, params: &TopKParams) -> Result<Self> {
        let grid = params.yaw.map(|p| YawSearch::new(query, p)).transpose()?;
        Ok(Self {
            grid,
            query: query.clone(),
            params: *params,
        })
    }

    fn score<Id: Copy>(&self, id: Id, candidate: &Prepared) -> Match<Id> {
        match &self.grid {
            Some(grid) => {
                let estimate = grid.search(candidate, self.params.similarity, false);
                Match {
                    id,
                    similarity: estimate.best.similarity,
                    yaw: Some(estimate),
                }
            }
            None => Match {
                id,
                similarity: self.query.similarity(candidate, self.params.similarity),
                yaw: None,
            },
        }
    }
}

/// Best first; ties by ascending id so results are deterministic.
pub(crate) fn rank<Id: Ord>(a: &Match<Id>, b: &Match<Id>) -> std::cmp::Ordering {
    b.similarity
        .total_cmp(&a.similarity)
        .then_with(|| a.id.cmp(&b.id))
}

/// The k best candidates with their similarity (and yaw), best first.
pub fn top_k<'c, Id>(
    query: &Prepared,
    candidates: &[(Id, &'c Prepared)],
    params: &TopKParams,
) -> Result<(Vec<Match<Id>>, SearchStats)>
where
    Id: Ord + Copy + Send + Sync,
{
    let scorer = Scorer::new(query, params)?;
    let floor = similarity_floor(params.min_similarity)?;
    let mut stats = SearchStats {
        candidates: candidates.len(),
        ..SearchStats::default()
    };
    let comparable: Vec<&(Id, &'c Prepared)> = candidates
        .iter()
        .filter(|(_, c)| c.scheme() == query.scheme())
        .collect();
    stats.other_scheme = candidates.len() - comparable.len();
    if params.k == 0 || comparable.is_empty() {
        return Ok((Vec::new(), stats));
    }
    let parallel = comparable.len() >= PARALLEL_MIN;
    let sim = params.similarity;
    let order = by_cs_bound(query, &comparable, sim, parallel);

    let visited = best_in_bound_order(
        &order,
        params.k,
        floor,
        parallel,
        |cand, threshold| query.upper_bound_until(cand, sim, threshold) < threshold,
        |id, cand| Ok((scorer.score(id, cand), ())),
    )?;
    stats.pruned_by_pair_bound = visited.pruned_by_finer_bound;
    stats.evaluated = visited.evaluated;
    stats.pruned_by_order = comparable.len() - stats.pruned_by_pair_bound - stats.evaluated;
    Ok((visited.best.into_iter().map(|(m, ())| m).collect(), stats))
}

/// `candidates` with their Cauchy–Schwarz bound against `query`, highest bound
/// first (ties by id): the visiting order of [`best_in_bound_order`].
pub(crate) fn by_cs_bound<'c, Id>(
    query: &Prepared,
    candidates: &[&(Id, &'c Prepared)],
    similarity: SimilarityParams,
    parallel: bool,
) -> Vec<(f64, Id, &'c Prepared)>
where
    Id: Ord + Copy + Send + Sync,
{
    let bound = |c: &&(Id, &'c Prepared)| (query.upper_bound_cs(c.1, similarity), c.0, c.1);
    let mut order: Vec<(f64, Id, &'c Prepared)> = if parallel {
        candidates.par_iter().map(bound).collect()
    } else {
        candidates.iter().map(bound).collect()
    };
    order.sort_by(|a, b| b.0.total_cmp(&a.0).then_with(|| a.1.cmp(&b.1)));
    order
}

/// A worker that panicked leaves nothing half-done here: every update is one
/// push-sort-truncate, so a poisoned lock still holds a consistent list.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn into_inner<T>(m: Mutex<T>) -> T {
    m.into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// What [`best_in_bound_order`] found, and did besides skipping by order.
pub(crate) struct Visited<Id, X> {
    /// Best first, with each match's payload.
    pub best: Vec<(Match<Id>, X)>,
    pub pruned_by_finer_bound: usize,
    pub evaluated: usize,
}

/// The k best of `order` (sorted by a first upper bound, highest first) at or
/// above `floor`, ranked like [`top_k`]; `finer_below(candidate, t)` may say that
/// a tighter bound is below t, and `score` gives the exact match plus a payload.
///
/// Workers take candidates in order from a shared counter and prune against a
/// shared threshold, max(k-th score so far, floor), so no batch waits for its
/// slowest member. The threshold only rises and never exceeds the final k-th
/// score, so whatever the timing the result is exact; only the counts vary.
pub(crate) fn best_in_bound_order<Id, C, X>(
    order: &[(f64, Id, C)],
    k: usize,
    floor: f64,
    parallel: bool,
    finer_below: impl Fn(C, f64) -> bool + Sync,
    score: impl Fn(Id, C) -> Result<(Match<Id>, X)> + Sync,
) -> Result<Visited<Id, X>>
where
    Id: Ord + Copy + Send + Sync,
    C: Copy + Sync,
    X: Send,
{
    let next = AtomicUsize::new(0);
    let threshold = AtomicU64::new(floor.to_bits());
    let best: Mutex<Vec<(Match<Id>, X)>> = Mutex::new(Vec::with_capacity(k + 1));
    let failure = Mutex::new(None);
    let (pruned, evaluated) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let work = || loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        let Some(&(bound, id, cand)) = order.get(i) else {
            break;
        };
        let t = f64::from_bits(threshold.load(Ordering::Acquire));
        if bound < t {
            // every later candidate's bound is lower still
            next.store(order.len(), Ordering::Relaxed);
            break;
        }
        if finer_below(cand, t) {
            pruned.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        let scored = match score(id, cand) {
            Ok(scored) => scored,
            Err(e) => {
                lock(&failure).get_or_insert(e);
                next.store(order.len(), Ordering::Relaxed);
                break;
            }
        };
        evaluated.fetch_add(1, Ordering::Relaxed);
        if scored.0.similarity >= floor {
            let mut best = lock(&best);
            best.push(scored);
            best.sort_by(|a, b| rank(&a.0, &b.0));
            best.truncate(k);
            if best.len() == k {
                let kth = best[k - 1].0.similarity.max(floor);
                threshold.store(kth.to_bits(), Ordering::Release);
            }
        }
    };
    // The workers are plain tasks that never wait for anything, spawned from
    // the caller's thread, which blocks. (Inside `for_each` or `scope`, a worker
    // waiting for its sibling steals other jobs meanwhile: under concurrent
    // queries it would run another whole query before finishing its own.) From a
    // pool thread, i.e. inside an outer parallel loop, the search runs inline.
    if parallel && rayon::current_thread_index().is_none() {
        rayon::in_place_scope(|s| {
            for _ in 0..rayon::current_num_threads() {
                s.spawn(|_| work());
            }
        });
    } else {
        work();
    }
    if let Some(e) = into_inner(failure) {
        return Err(e);
    }
    Ok(Visited {
        best: into_inner(best),
        pruned_by_finer_bound: pruned.into_inner(),
        evaluated: evaluated.into_inner(),
    })
}

/// `f` of every item, in order, computed on every thread of the pool (the caller
/// blocks): workers pull `chunk` items at a time from a shared counter and never
/// wait for one another, as in [`best_in_bound_order`]. Inline when the items fit
/// one chunk, or from a pool thread.
pub(crate) fn parallel_map<T: Sync, R: Send>(
    items: &[T],
    chunk: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let chunk = chunk.max(1);
    let threads = rayon::current_num_threads();
    if items.len() <= chunk || threads == 1 || rayon::current_thread_index().is_some() {
        return items.iter().map(f).collect();
    }
    let next = AtomicUsize::new(0);
    let parts: Mutex<Vec<(usize, Vec<R>)>> = Mutex::default();
    let work = || loop {
        let start = next.fetch_add(chunk, Ordering::Relaxed);
        if start >= items.len() {
            break;
        }
        let end = (start + chunk).min(items.len());
        let out: Vec<R> = items[start..end].iter().map(&f).collect();
        lock(&parts).push((start, out));
    };
    rayon::in_place_scope(|s| {
        for _ in 0..threads {
            s.spawn(|_| work());
        }
    });
    let mut parts = into_inner(parts);
    parts.sort_by_key(|p| p.0);
    parts.into_iter().flat_map(|p| p.1).collect()
}

/// Reference: score every candidate, no pruning. Same ranking as [`top_k`].
pub fn top_k_exhaustive<Id>(
    query: &Prepared,
    candidates: &[(Id, &Prepared)],
    params: &TopKParams,
) -> Result<Vec<Match<Id>>>
where
    Id: Ord + Copy + Send + Sync,
{
    let scorer = Scorer::new(query, params)?;
    let floor = similarity_floor(params.min_similarity)?;
    let mut all: Vec<Match<Id>> = candidates
        .par_iter()
        .filter(|(_, c)| c.scheme() == query.scheme())
        .map(|(id, c)| scorer.score(*id, c))
        .filter(|m| m.similarity >= floor)
        .collect();
    all.sort_by(rank);
    all.truncate(params.k);
    Ok(all)
}
