//! A screened top-k (SPEC §8): fast by default, exact on request, and saying
//! which it delivered.
//!
//! 1. Every candidate's screen bound ([`crate::screen`]): an upper bound on any
//!    similarity the search can report, yaw and origin offset free, from a few
//!    resident arrays. Candidates whose bound is below `min_similarity` are out.
//! 2. The grid stage of the search on `grid` of the best `shortlist` by bound
//!    (half of them by bound, the rest by a sweep: a sparse grid stage, 5
//!    offsets at every other yaw), against resident stand-ins ([`stand_in`]: the entries'
//!    mixtures merged to [`STAND_IN_COMPONENTS`] per bin): a cheap estimate of
//!    each one's score.
//! 3. The refinement levels alone, on the stand-ins of the best `levels` by that
//!    estimate, in f32: a closer estimate (to keep the exhaustive top-10 it
//!    needs depth 27 where the grid's needs 146 on rgYn8 piles, 54 against 116
//!    on rgY32, at a fifth to a tenth of a full search's cost; BENCHMARKS.md,
//!    "Fleet scale").
//! 4. The full search (the refinement, then the yaw search, on the full
//!    descriptor, which the caller loads on demand) on the best `refine` by
//!    the closest estimate made.
//! 5. Certification: candidates not yet searched are searched in bound order
//!    while their bound reaches the k-th score (a tie could still enter), up to a
//!    budget. If none is left the result is proven equal to scoring every
//!    candidate ([`exhaustive`]); with `exact` the budget is unlimited, so it
//!    always is.
//! 6. The matches returned get their yaw from the plan's yaw channels, if set.
//!
//! What a candidate scores does not depend on which stage searched it: the grid
//! stage's start is a function of the query and that candidate alone, and the
//! middle stage only orders.

use std::collections::HashMap;
use std::sync::Arc;

use super::error::Result;
use super::fusion::reduced;
use super::orientation::YawSearchParams;
use super::origin::{GridBest, OriginSearch, OriginSearchParams};
use super::screen::{Screen, ScreenParams, ScreenQuery, ScreenSet, Slot};
use super::search::{parallel_map, rank, similarity_floor, Match};
use super::similarity::{Precision, Prepared, SimilarityParams};
use super::Spatiogram;

/// Components per bin of the stand-ins the grid stage runs on.
pub const STAND_IN_COMPONENTS: usize = 2;

/// The stand-in of a stored entry (kept resident; the full entry need not be).
pub fn stand_in(entry: &Spatiogram) -> Spatiogram {
    reduced(entry, STAND_IN_COMPONENTS)
}

/// How a query is scored against one candidate: what "exhaustive" means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scoring {
    /// Compared as given (yaw 0).
    AsGiven,
    /// The yaw search (SPEC §6).
    Yaw(YawSearchParams),
    /// The query-origin search with the yaw ([`OriginSearch`]).
    Origin(OriginSearchParams, YawSearchParams),
}

/// A query compiled for screened search.
pub struct QueryPlan {
    similarity: SimilarityParams,
    prepared: Prepared,
    screen: ScreenQuery,
    /// The origin search (with a single zero offset and no refinement for the
    /// yaw-only scoring); `None` compares as given.
    search: Option<OriginSearch>,
    /// The channels returned matches' yaw is estimated from (`None`: all).
    yaw_channels: Option<Vec<usize>>,
}

impl QueryPlan {
    pub fn new(
        query: &Spatiogram,
        scoring: Scoring,
        similarity: SimilarityParams,
        screen: &ScreenParams,
    ) -> Result<Self> {
        let prepared = Prepared::new(query);
        let screen_query =
            ScreenQuery::new(&Screen::new(query, &prepared, screen), screen, similarity);
        let search = match scoring {
            Scoring::AsGiven => None,
            Scoring::Yaw(yaw) => Some(OriginSearch::new(
                query,
                OriginSearchParams::yaw_only(),
                yaw,
            )?),
            Scoring::Origin(origin, yaw) => Some(OriginSearch::new(query, origin, yaw)?),
        };
        Ok(Self {
            similarity,
            prepared,
            screen: screen_query,
            search,
            yaw_channels: None,
        })
    }

    pub fn prepared(&self) -> &Prepared {
        &self.prepared
    }

    pub fn screen(&self) -> &ScreenQuery {
        &self.screen
    }

    /// The search to sweep with, when a sweep (a sparse grid stage) is cheaper
    /// than the grid stage: with an origin grid.
    fn sweeper(&self) -> Option<&OriginSearch> {
        self.search.as_ref().filter(|s| s.grid_len() > 1)
    }

    /// The grid stage against a stand-in: its estimate of the score, and where the
    /// refinement starts.
    fn grid(&self, stand_in: &Prepared) -> (f64, Option<GridBest>) {
        match &self.search {
            Some(search) => {
                let best = search.grid_best(stand_in, self.similarity);
                (best.similarity, Some(best))
            }
            None => (self.prepared.similarity(stand_in, self.similarity), None),
        }
    }

    /// The search whose refinement levels make the middle stage; `None` when the
    /// scoring has no refinement (the grid's estimate is then as close as it gets).
    fn leveller(&self) -> Option<&OriginSearch> {
        self.search
            .as_ref()
            .filter(|s| s.params().refine_levels > 0)
    }

    /// The candidate's score (what exhaustive search gives it), from its grid
    /// start (computed when not given), with its yaw estimate on every channel.
    fn score<Id: Copy>(
        &self,
        id: Id,
        stand_in: &Prepared,
        full: &Arc<Prepared>,
        start: Option<GridBest>,
    ) -> Result<ScreenedMatch<Id>> {
        let Some(search) = &self.search else {
            return Ok(ScreenedMatch {
                found: Match {
                    id,
                    similarity: self.prepared.similarity(full, self.similarity),
                    yaw: None,
                },
                offset_m: [0.0, 0.0],
                full: Arc::clone(full),
            });
        };
        let start = start.unwrap_or_else(|| search.grid_best(stand_in, self.similarity));
        // The refinement runs on the full descriptor: on the stand-in it finds
        // offsets a few centimetres off, and the yaw read there doubles its median
        // error (mixed benchmark: 14.1° against 7.1°; BENCHMARKS.md "Fleet scale").
        let found = search.refine(full, full, start, self.similarity)?;
        Ok(ScreenedMatch {
            found: Match {
                id,
                similarity: found.estimate.best.similarity,
                yaw: Some(found.estimate),
            },
            offset_m: found.offset_m,
            full: Arc::clone(full),
        })
    }

    /// The matches a search returns get their yaw estimate from the plan's yaw
    /// channels ([`QueryPlan::with_yaw_channels`]), in parallel: only these, not
    /// every candidate scored.
    fn finish<Id: Send + Sync>(&self, matches: &mut [ScreenedMatch<Id>]) -> Result<()> {
        let (Some(search), Some(keep)) = (&self.search, &self.yaw_channels) else {
            return Ok(());
        };
        let estimates = parallel_map(matches, 1, |m| {
            search.yaw_on_channels(&m.full, m.offset_m, keep, self.similarity)
        });
        for (m, e) in matches.iter_mut().zip(estimates) {
            m.found.yaw = Some(e?);
        }
        Ok(())
    }

    /// Estimate the returned matches' yaw from these channels only (their
    /// similarity, which ranks them, keeps every channel): the service's yaw cue.
    pub fn with_yaw_channels(mut self, keep: Option<Vec<usize>>) -> Self {
        self.yaw_channels = keep;
        self
    }
}

/// A stored entry as the search sees it: its id, its screen in the set, and its
/// stand-in.
#[derive(Debug, Clone, Copy)]
pub struct Candidate<'a, Id> {
    pub id: Id,
    pub slot: Slot,
    pub stand_in: &'a Prepared,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScreenedParams {
    pub k: usize,
    /// Only matches at or above this similarity (fewer than k if need be); also
    /// drops every candidate whose bound is below it before any search.
    pub min_similarity: Option<f64>,
    /// Search until the result is proven equal to exhaustive search.
    pub exact: bool,
    /// Candidates (best by bound) considered for the grid stage: at least `grid`.
    pub shortlist: usize,
    /// The shortlist is at least this share of the comparable candidates: the
    /// true entry's rank by bound grows with the registry (at 100k, 480 lost it in
    /// 3 of 40 queries that 1,000 found; BENCHMARKS.md, "Fleet scale").
    pub shortlist_share: f64,
    /// Candidates given the grid stage, at least 2 × `refine`: the best half of
    /// the shortlist by bound, the rest by the sweep (5 of the grid's 15 offsets
    /// at every other yaw); with as many candidates as the shortlist, no sweep.
    pub grid: usize,
    /// Candidates (best by the grid's estimate) given the middle stage, the
    /// refinement levels on their stand-in, at least `refine`; 0 skips it.
    pub levels: usize,
    /// Candidates (best by the middle stage's estimate, or the grid's) given the
    /// full search: at least 2k.
    pub refine: usize,
    /// Further candidates searched, in bound order, to try to certify a default
    /// query.
    pub certify: usize,
}

impl Default for ScreenedParams {
    /// k = 10, shortlist 480 or 1 % of the candidates, grid 128, levels 64, refine
    /// 24, certify 0: on the benchmark
    /// population a budget of 32 more searches never certified a result at 1k or
    /// 10k landmarks (certifying takes thousands) and cost a third of the query
    /// (BENCHMARKS.md, "Fleet scale"); a result is still proven when the bounds
    /// alone show it.
    fn default() -> Self {
        Self {
            k: 10,
            min_similarity: None,
            exact: false,
            shortlist: SHORTLIST,
            shortlist_share: SHORTLIST_SHARE,
            grid: GRID,
            levels: LEVELS,
            refine: REFINE,
            certify: 0,
        }
    }
}

/// What a screened search did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScreenedStats {
    pub candidates: usize,
    /// Of another binning scheme: not comparable, not scored.
    pub other_scheme: usize,
    /// Bound below `min_similarity`.
    pub below_floor: usize,
    /// Given the sweep on their stand-in.
    pub swept: usize,
    /// Given the grid stage on their stand-in.
    pub gridded: usize,
    /// Given the middle stage on their stand-in.
    pub leveled: usize,
    /// Given the full search.
    pub searched: usize,
}

/// One match of a screened search.
#[derive(Debug, Clone)]
pub struct ScreenedMatch<Id> {
    pub found: Match<Id>,
    /// The origin offset it scored best at (view-frame x, z; `[0, 0]` without the
    /// origin search).
    pub offset_m: [f64; 2],
    /// The full descriptor it was scored on.
    pub full: Arc<Prepared>,
}

#[derive(Debug, Clone)]
pub struct Screened<Id> {
    /// Best first, ties by ascending id.
    pub matches: Vec<ScreenedMatch<Id>>,
    /// Proven equal to exhaustive search (always with `exact`).
    pub exact: bool,
    pub stats: ScreenedStats,
}

/// Default depths of the stages: BENCHMARKS.md, "Fleet scale".
const SHORTLIST: usize = 480;
const SHORTLIST_SHARE: f64 = 0.01;
const GRID: usize = 128;
const LEVELS: usize = 64;
const REFINE: usize = 24;

/// Candidates scored per round (each round loads its full descriptors at once).
const ROUND: usize = 16;

/// The screened top-k of `plan` over `candidates` (their screens in `set`).
/// `load` gives the full descriptors of the candidates it is asked for, in that
/// order (the registry reads them from its cache or the database).
pub fn screened_top_k<Id>(
    plan: &QueryPlan,
    candidates: &[Candidate<'_, Id>],
    set: &ScreenSet,
    params: &ScreenedParams,
    mut load: impl FnMut(&[Id]) -> Result<Vec<Arc<Prepared>>>,
) -> Result<Screened<Id>>
where
    Id: Ord + Copy + Send + Sync,
{
    let floor = similarity_floor(params.min_similarity)?;
    let mut stats = ScreenedStats {
        candidates: candidates.len(),
        ..ScreenedStats::default()
    };
    let k = params.k;
    if k == 0 {
        return Ok(Screened {
            matches: Vec::new(),
            exact: true,
            stats,
        });
    }
    // 1. bounds, highest first (ties by id)
    let bounds = parallel_map(candidates, 512, |c| set.bound(plan.screen(), c.slot));
    let mut order: Vec<(f64, usize)> = Vec::with_capacity(candidates.len());
    for (i, b) in bounds.into_iter().enumerate() {
        match b {
            None => stats.other_scheme += 1,
            Some(b) if b < floor => stats.below_floor += 1,
            Some(b) => order.push((b, i)),
        }
    }
    order.sort_by(|a, b| {
        b.0.total_cmp(&a.0)
            .then_with(|| candidates[a.1].id.cmp(&candidates[b.1].id))
    });

    // 2. the sweep on the shortlist, the grid stage on the best by it
    let refine = params.refine.max(2 * k);
    let grid = params.grid.max(2 * refine).min(order.len());
    let by_share = (order.len() as f64 * params.shortlist_share.clamp(0.0, 1.0)).ceil() as usize;
    let shortlist = params.shortlist.max(by_share).max(grid).min(order.len());
    let mut to_grid: Vec<usize> = order[..shortlist].iter().map(|&(_, i)| i).collect();
    if let Some(sweeper) = plan.sweeper().filter(|_| shortlist > grid) {
        // The bound's best half goes to the grid whatever the sweep says: the
        // sweep, on a sparse grid, underrates a query whose origin is off
        // (BENCHMARKS.md, "Fleet scale": `depth_study`, `estimate_study`).
        let by_bound = grid / 2;
        let mut swept = parallel_map(&to_grid[by_bound..], 32, |&i| {
            (i, sweeper.sweep(candidates[i].stand_in, plan.similarity))
        });
        stats.swept = swept.len();
        swept.sort_by(|a, b| {
            b.1.total_cmp(&a.1)
                .then_with(|| candidates[a.0].id.cmp(&candidates[b.0].id))
        });
        to_grid.truncate(by_bound);
        to_grid.extend(swept[..grid - by_bound].iter().map(|&(i, _)| i));
    } else {
        to_grid.truncate(grid);
    }
    let gridded = parallel_map(&to_grid, 16, |&i| (i, plan.grid(candidates[i].stand_in)));
    stats.gridded = gridded.len();
    let mut by_estimate: Vec<&(usize, (f64, Option<GridBest>))> = gridded.iter().collect();
    by_estimate.sort_by(|a, b| {
        b.1 .0
            .total_cmp(&a.1 .0)
            .then_with(|| candidates[a.0].id.cmp(&candidates[b.0].id))
    });
    let starts: HashMap<usize, Option<GridBest>> =
        gridded.iter().map(|&(i, (_, start))| (i, start)).collect();
    // 3. the middle stage on the best by the grid: its estimate replaces theirs
    let mut first: Vec<(usize, f64)> = by_estimate.iter().map(|g| (g.0, g.1 .0)).collect();
    if let Some(leveller) = plan.leveller().filter(|_| params.levels > 0) {
        first.truncate(params.levels.max(refine));
        first = parallel_map(&first, 4, |&(i, grid)| {
            let estimate = starts[&i].map_or(grid, |start| {
                leveller
                    .refine_levels(
                        candidates[i].stand_in,
                        start,
                        plan.similarity,
                        Precision::Coarse,
                    )
                    .similarity
            });
            (i, estimate)
        });
        stats.leveled = first.len();
        first.sort_by(|a, b| {
            b.1.total_cmp(&a.1)
                .then_with(|| candidates[a.0].id.cmp(&candidates[b.0].id))
        });
    }
    let first: Vec<usize> = first.iter().take(refine).map(|g| g.0).collect();

    let mut searched = vec![false; candidates.len()];
    let mut best: Vec<ScreenedMatch<Id>> = Vec::with_capacity(k + ROUND);
    let threshold = |best: &[ScreenedMatch<Id>]| {
        if best.len() == k {
            best[k - 1].found.similarity.max(floor)
        } else {
            floor
        }
    };
    let mut search_round = |round: &[usize], best: &mut Vec<ScreenedMatch<Id>>| -> Result<()> {
        let ids: Vec<Id> = round.iter().map(|&i| candidates[i].id).collect();
        let fulls = load(&ids)?;
        let jobs: Vec<(usize, Arc<Prepared>)> = round.iter().copied().zip(fulls).collect();
        let scored = parallel_map(&jobs, 1, |(i, full)| {
            let c = &candidates[*i];
            let start = starts.get(i).copied().flatten();
            plan.score(c.id, c.stand_in, full, start)
        });
        for m in scored {
            let m = m?;
            if m.found.similarity >= floor {
                best.push(m);
            }
        }
        best.sort_by(|a, b| rank(&a.found, &b.found));
        best.truncate(k);
        Ok(())
    };
    for round in first.chunks(ROUND) {
        search_round(round, &mut best)?;
        for &i in round {
            searched[i] = true;
        }
    }
    stats.searched = first.len();

    // 5. certification: whatever may still tie or beat the k-th, in bound order
    let mut budget = if params.exact {
        usize::MAX
    } else {
        params.certify
    };
    let mut cursor = 0;
    loop {
        let t = threshold(&best);
        let mut round = Vec::with_capacity(ROUND);
        while cursor < order.len() && round.len() < ROUND && budget > 0 {
            let (bound, i) = order[cursor];
            if bound < t {
                break;
            }
            cursor += 1;
            if !searched[i] {
                round.push(i);
                budget -= 1;
            }
        }
        if round.is_empty() {
            break;
        }
        search_round(&round, &mut best)?;
        for &i in &round {
            searched[i] = true;
        }
        stats.searched += round.len();
    }
    let t = threshold(&best);
    let exact = order
        .iter()
        .find(|(_, i)| !searched[*i])
        .is_none_or(|(bound, _)| *bound < t);
    plan.finish(&mut best)?;
    Ok(Screened {
        matches: best,
        exact,
        stats,
    })
}

/// Reference: every comparable candidate scored as the screened search scores
/// it, no screen. Same ranking as [`screened_top_k`].
pub fn exhaustive<Id>(
    plan: &QueryPlan,
    candidates: &[(Id, &Prepared, &Arc<Prepared>)],
    k: usize,
    min_similarity: Option<f64>,
) -> Result<Vec<(Match<Id>, [f64; 2])>>
where
    Id: Ord + Copy + Send + Sync,
{
    let floor = similarity_floor(min_similarity)?;
    let scored = parallel_map(candidates, 1, |(id, stand_in, full)| {
        (full.scheme() == plan.prepared.scheme())
            .then(|| plan.score(*id, stand_in, full, None))
            .transpose()
    });
    let mut all = Vec::new();
    for s in scored {
        if let Some(m) = s? {
            if m.found.similarity >= floor {
                all.push(m);
            }
        }
    }
    all.sort_by(|a, b| rank(&a.found, &b.found));
    all.truncate(k);
    plan.finish(&mut all)?;
    Ok(all.into_iter().map(|m| (m.found, m.offset_m)).collect())
}

/// How [`crate::TopKParams`] and an optional origin search define the scoring.
pub fn scoring(yaw: Option<YawSearchParams>, origin: Option<OriginSearchParams>) -> Scoring {
    match (yaw, origin) {
        (None, _) => Scoring::AsGiven,
        (Some(y), None) => Scoring::Yaw(y),
        (Some(y), Some(o)) => Scoring::Origin(o, y),
    }
}

/// Stored entries compiled for screened search, all resident: what the benchmarks
/// and tests rank against (the registry keeps the same parts in its index, with
/// the full descriptors loaded on demand).
pub struct Entries<Id> {
    ids: Vec<Id>,
    stand_ins: Vec<Prepared>,
    fulls: Vec<Arc<Prepared>>,
    set: ScreenSet,
    screen: ScreenParams,
}

impl<Id: Ord + Copy + Send + Sync> Entries<Id> {
    pub fn new(entries: &[(Id, &Spatiogram)]) -> Self {
        let screen = ScreenParams::default();
        let compiled = parallel_map(entries, 1, |(_, s)| {
            let full = Prepared::new(s);
            let screen = Screen::new(s, &full, &screen);
            (Prepared::new(&stand_in(s)), Arc::new(full), screen)
        });
        let mut set = ScreenSet::default();
        let (mut stand_ins, mut fulls) = (Vec::new(), Vec::new());
        for (stand_in, full, screen) in compiled {
            set.push(&screen);
            stand_ins.push(stand_in);
            fulls.push(full);
        }
        Self {
            ids: entries.iter().map(|e| e.0).collect(),
            stand_ins,
            fulls,
            set,
            screen,
        }
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The full descriptor of `id`.
    pub fn full(&self, id: Id) -> Option<&Arc<Prepared>> {
        self.ids
            .iter()
            .position(|&i| i == id)
            .map(|i| &self.fulls[i])
    }

    pub fn plan(
        &self,
        query: &Spatiogram,
        scoring: Scoring,
        similarity: SimilarityParams,
    ) -> Result<QueryPlan> {
        QueryPlan::new(query, scoring, similarity, &self.screen)
    }

    /// The screened top-k of `plan` over every entry.
    pub fn search(&self, plan: &QueryPlan, params: &ScreenedParams) -> Result<Screened<Id>> {
        let candidates: Vec<Candidate<'_, usize>> = (0..self.ids.len())
            .map(|i| Candidate {
                id: i,
                slot: i as Slot,
                stand_in: &self.stand_ins[i],
            })
            .collect();
        let found = screened_top_k(plan, &candidates, &self.set, params, |ids| {
            Ok(ids.iter().map(|&i| Arc::clone(&self.fulls[i])).collect())
        })?;
        Ok(Screened {
            matches: found
                .matches
                .into_iter()
                .map(|m| ScreenedMatch {
                    found: Match {
                        id: self.ids[m.found.id],
                        similarity: m.found.similarity,
                        yaw: m.found.yaw,
                    },
                    offset_m: m.offset_m,
                    full: m.full,
                })
                .collect(),
            exact: found.exact,
            stats: found.stats,
        })
    }

    /// Every entry scored (no screen): the reference [`Entries::search`] is held to.
    pub fn exhaustive(
        &self,
        plan: &QueryPlan,
        k: usize,
        min_similarity: Option<f64>,
    ) -> Result<Vec<(Match<Id>, [f64; 2])>> {
        let all: Vec<(usize, &Prepared, &Arc<Prepared>)> = (0..self.ids.len())
            .map(|i| (i, &self.stand_ins[i], &self.fulls[i]))
            .collect();
        Ok(exhaustive(plan, &all, k, min_similarity)?
            .into_iter()
            .map(|(m, offset)| {
                (
                    Match {
                        id: self.ids[m.id],
                        similarity: m.similarity,
                        yaw: m.yaw,
                    },
                    offset,
                )
            })
            .collect())
    }

    /// The k best entries for `query`, best first (ties by id), exactly as scoring
    /// every entry would rank them: with the yaw search, and the origin search as
    /// well when `origin` is given; compared as given when `params.yaw` is `None`.
    /// The one ranking the benchmarks run, and the registry with `exact`.
    pub fn rank(
        &self,
        query: &Spatiogram,
        params: &crate::TopKParams,
        origin: Option<OriginSearchParams>,
    ) -> Result<Vec<ScreenedMatch<Id>>> {
        let plan = self.plan(query, scoring(params.yaw, origin), params.similarity)?;
        let screened = ScreenedParams {
            k: params.k,
            min_similarity: params.min_similarity,
            exact: true,
            ..ScreenedParams::default()
        };
        Ok(self.search(&plan, &screened)?.matches)
    }
}
