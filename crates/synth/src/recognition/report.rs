//! What a recognition run measured: accuracy, yaw errors, per-landmark figures,
//! confusions, frame diagnostics; as text and as a BENCHMARKS.md row.

use std::fmt;

use super::dataset::FrameStats;
use super::EntryInfo;

/// Diagnostics over many frames.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameSummary {
    pub frames: usize,
    pub mean_points: f64,
    pub mean_landmark_share: f64,
    pub min_landmark_share: f64,
    pub median_origin_offset_m: f64,
    pub max_origin_offset_m: f64,
}

impl FrameSummary {
    pub(super) fn of(stats: &[FrameStats]) -> FrameSummary {
        if stats.is_empty() {
            return FrameSummary::default();
        }
        let n = stats.len() as f64;
        let offsets: Vec<f64> = stats.iter().map(|s| s.origin_offset_m).collect();
        let offset = ErrorStats::of(&offsets).expect("non-empty");
        FrameSummary {
            frames: stats.len(),
            mean_points: stats.iter().map(|s| s.points as f64).sum::<f64>() / n,
            mean_landmark_share: stats.iter().map(|s| s.landmark_share).sum::<f64>() / n,
            min_landmark_share: stats
                .iter()
                .map(|s| s.landmark_share)
                .fold(f64::INFINITY, f64::min),
            median_origin_offset_m: offset.median,
            max_origin_offset_m: offset.max,
        }
    }
}

/// Median, 90th percentile and maximum of a list of errors. The median of an even
/// count is the mean of the two middle values; the 90th percentile is the
/// nearest-rank one (the smallest value at least 90 % of the values do not exceed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    pub count: usize,
    pub median: f64,
    pub p90: f64,
    pub max: f64,
}

impl ErrorStats {
    pub fn of(values: &[f64]) -> Option<ErrorStats> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        let rank = ((0.9 * n as f64).ceil() as usize).clamp(1, n);
        Some(ErrorStats {
            count: n,
            median,
            p90: v[rank - 1],
            max: v[n - 1],
        })
    }
}

/// One entry in a query's ranking.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranked {
    pub entry: usize,
    pub similarity: f64,
    /// Estimated yaw of the query in the entry's frame (degrees); `None` for the
    /// histogram baseline.
    pub yaw_deg: Option<f64>,
    /// The query origin offset (view-frame x, z, metres) at which it scored best.
    pub offset_m: [f64; 2],
}

/// What happened to one query.
#[derive(Debug, Clone, PartialEq)]
pub struct QueryOutcome {
    pub landmark: usize,
    pub azimuth_deg: f64,
    /// `None` when the pipeline rejected the frame (then both rankings are empty
    /// and the query counts as wrong).
    pub stats: Option<FrameStats>,
    /// All entries, best first (spatiogram top-k with yaw).
    pub ranking: Vec<Ranked>,
    /// All entries, best first, by [`histogram_similarity`].
    pub histogram_ranking: Vec<Ranked>,
}

/// Accuracy and yaw error of one ranking method.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodReport {
    pub method: String,
    pub queries: usize,
    /// Queries whose frame the pipeline rejected (counted as wrong).
    pub failed: usize,
    /// Queries whose top match is an entry of the right landmark.
    pub correct: usize,
    pub top1_accuracy: f64,
    /// Yaw error (degrees, circular) over the queries whose top match is correct.
    pub yaw_error_top1: Option<ErrorStats>,
    /// Share of the correct top-1 matches whose yaw error is at most 10°.
    pub yaw_within_10deg: Option<f64>,
    /// Yaw error (degrees) against the best-ranked entry of the right landmark, over
    /// every query with a spatiogram, whatever its rank.
    pub yaw_error_all: Option<ErrorStats>,
    /// `confusion[true][predicted]`, landmark indices; rows sum to the landmark's
    /// queries minus its failures.
    pub confusion: Vec<Vec<usize>>,
    pub correct_per_landmark: Vec<usize>,
    pub queries_per_landmark: Vec<usize>,
    /// Median yaw error (degrees) of each landmark's correct top-1 matches.
    pub yaw_median_per_landmark: Vec<Option<f64>>,
}

/// The outcome of one recipe on a [`Dataset`].
#[derive(Debug, Clone, PartialEq)]
pub struct RecognitionReport {
    pub recipe: String,
    pub landmark_names: Vec<String>,
    pub entries: Vec<EntryInfo>,
    pub spatiogram: MethodReport,
    pub histogram: MethodReport,
    pub enrol_views: usize,
    /// Enrolment views the pipeline rejected (left out of their entry).
    pub enrol_failures: usize,
    pub enrol_frames: FrameSummary,
    pub query_frames: FrameSummary,
    pub outcomes: Vec<QueryOutcome>,
}

impl RecognitionReport {
    /// One Markdown table row: recipe, top-1, median / p90 yaw error (correct
    /// top-1), histogram top-1.
    pub fn markdown_row(&self) -> String {
        let s = &self.spatiogram;
        let yaw = s.yaw_error_top1.map_or("–".to_owned(), |e| {
            format!("{:.1}° / {:.1}°", e.median, e.p90)
        });
        format!(
            "| {} | {:.1} % ({}/{}) | {} | {:.1} % |",
            self.recipe,
            100.0 * s.top1_accuracy,
            s.correct,
            s.queries,
            yaw,
            100.0 * self.histogram.top1_accuracy,
        )
    }

    /// The landmarks' most frequent wrong answers, worst first:
    /// (true, predicted, count).
    pub fn confusions(&self, method: &MethodReport) -> Vec<(String, String, usize)> {
        let mut out = Vec::new();
        for (t, row) in method.confusion.iter().enumerate() {
            for (p, &count) in row.iter().enumerate() {
                if p != t && count > 0 {
                    out.push((
                        self.landmark_names[t].clone(),
                        self.landmark_names[p].clone(),
                        count,
                    ));
                }
            }
        }
        out.sort_by(|a, b| b.2.cmp(&a.2).then_with(|| a.cmp(b)));
        out
    }
}

fn write_method(
    f: &mut fmt::Formatter<'_>,
    report: &RecognitionReport,
    m: &MethodReport,
) -> fmt::Result {
    write!(
        f,
        "  {:<10} top-1 {:5.1} % ({}/{}, {} rejected)",
        m.method,
        100.0 * m.top1_accuracy,
        m.correct,
        m.queries,
        m.failed
    )?;
    match m.yaw_error_top1 {
        Some(e) => write!(
            f,
            "; yaw error over correct top-1: median {:.2}°, p90 {:.2}°, max {:.1}°, {:.0} % within 10°",
            e.median,
            e.p90,
            e.max,
            100.0 * m.yaw_within_10deg.unwrap_or(0.0)
        )?,
        None => write!(f, "; no yaw")?,
    }
    if let Some(e) = m.yaw_error_all {
        write!(
            f,
            "; against the true entry, all queries: median {:.2}°, p90 {:.2}°",
            e.median, e.p90
        )?;
    }
    writeln!(f)?;
    let wrong = report.confusions(m);
    if !wrong.is_empty() {
        let list: Vec<String> = wrong
            .iter()
            .take(8)
            .map(|(t, p, c)| format!("{t}→{p} ×{c}"))
            .collect();
        writeln!(f, "    confusions: {}", list.join(", "))?;
    }
    Ok(())
}

impl RecognitionReport {
    /// Per landmark: correct top-1 / queries and the median yaw error, one line each.
    pub fn per_landmark(&self, method: &MethodReport) -> String {
        let mut out = String::new();
        for (i, name) in self.landmark_names.iter().enumerate() {
            let yaw =
                method.yaw_median_per_landmark[i].map_or("–".to_owned(), |m| format!("{m:.1}°"));
            out += &format!(
                "{name:>24}: {:>2}/{:<2} yaw median {yaw}\n",
                method.correct_per_landmark[i], method.queries_per_landmark[i]
            );
        }
        out
    }
}

impl fmt::Display for RecognitionReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "recipe {}: {} entries from {} views ({} rejected), {} queries",
            self.recipe,
            self.entries.len(),
            self.enrol_views,
            self.enrol_failures,
            self.spatiogram.queries
        )?;
        for (what, s) in [("enrol", &self.enrol_frames), ("query", &self.query_frames)] {
            writeln!(
                f,
                "  {what} frames: {:.0} points on average, landmark share mean {:.3} (min {:.3}), origin off the axis median {:.3} m (max {:.3} m)",
                s.mean_points,
                s.mean_landmark_share,
                s.min_landmark_share,
                s.median_origin_offset_m,
                s.max_origin_offset_m
            )?;
        }
        write_method(f, self, &self.spatiogram)?;
        write_method(f, self, &self.histogram)
    }
}
