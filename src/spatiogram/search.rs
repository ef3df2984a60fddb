//! Top-k search over many stored spatiograms, with orientation (SPEC §5–6).
//!
//! Exact with respect to running the same yaw search on every candidate: a
//! candidate is skipped only when a rotation-free upper bound on anything its
//! yaw search could return is strictly below the current k-th best score.
//!
//! Cost model (what makes a 10k query fast): the query is rotated once per grid
//! yaw and shared by all candidates; every candidate gets the O(bins)
//! Cauchy–Schwarz bound; candidates are then visited in decreasing bound order,
//! in parallel batches, and only those whose tighter pairwise bound still beats
//! the k-th score pay for a full yaw search.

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

/// What a search did, for metrics and benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SearchStats {
    pub candidates: usize,
    /// Candidates of another binning scheme, which are not comparable and not scored.
    pub other_scheme: usize,
    /// Skipped without touching their components (bound order reached the k-th score).
    pub pruned_by_order: usize,
    pub pruned_by_cs_bound: usize,
    pub pruned_by_pair_bound: usize,
    /// Candidates that got a full evaluation.
    pub evaluated: usize,
}

/// Candidates per parallel batch per worker thread: small enough that the k-th
/// score tightens quickly, large enough to keep every core busy.
const BATCH_PER_THREAD: usize = 4;

/// Below this many candidates the search runs on the calling thread.
const PARALLEL_MIN: usize = 64;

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

    let bound_cs = |c: &&(Id, &'c Prepared)| (query.upper_bound_cs(c.1, sim), c.0, c.1);
    let mut order: Vec<(f64, Id, &'c Prepared)> = if parallel {
        comparable.par_iter().map(bound_cs).collect()
    } else {
        comparable.iter().map(bound_cs).collect()
    };
    order.sort_by(|a, b| b.0.total_cmp(&a.0).then_with(|| a.1.cmp(&b.1)));

    let mut best: Vec<Match<Id>> = Vec::with_capacity(params.k + 1);
    let kth = |best: &Vec<Match<Id>>| {
        if best.len() == params.k {
            best[params.k - 1].similarity.max(floor)
        } else {
            floor
        }
    };
    let batch = if parallel {
        BATCH_PER_THREAD * rayon::current_num_threads()
    } else {
        1
    };
    let mut next = 0;
    while next < order.len() {
        let threshold = kth(&best);
        if order[next].0 < threshold {
            stats.pruned_by_order += order.len() - next;
            break;
        }
        let chunk = &order[next..(next + batch).min(order.len())];
        next += chunk.len();
        // Outcome per candidate: Ok(match), Err(false) = CS-pruned, Err(true) = pair-pruned.
        let visit = |&(cs, id, cand): &(f64, Id, &Prepared)| {
            if cs < threshold {
                return Err(false);
            }
            if query.upper_bound(cand, sim) < threshold {
                return Err(true);
            }
            Ok(scorer.score(id, cand))
        };
        let outcomes: Vec<std::result::Result<Match<Id>, bool>> = if parallel {
            chunk.par_iter().map(visit).collect()
        } else {
            chunk.iter().map(visit).collect()
        };
        for outcome in outcomes {
            match outcome {
                Ok(m) => {
                    stats.evaluated += 1;
                    if m.similarity >= floor {
                        best.push(m);
                    }
                }
                Err(false) => stats.pruned_by_cs_bound += 1,
                Err(true) => stats.pruned_by_pair_bound += 1,
            }
        }
        best.sort_by(rank);
        best.truncate(params.k);
    }
    Ok((best, stats))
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
