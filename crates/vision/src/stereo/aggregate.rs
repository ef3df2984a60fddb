//! Semi-global cost aggregation.
//!
//! The image is covered by two sweeps: `Down` visits rows top to bottom and aggregates the
//! paths arriving from the left, from above and (8 paths) from the two upper diagonals; `Up`
//! visits rows bottom to top with the mirrored paths. A sweep only keeps the previous row's
//! path costs, so the sweeps are cheap in memory; what they share is one volume of per-pixel
//! partial sums (`volume.rs`). The driver in `mod.rs` runs the sweeps concurrently in two
//! phases (each sweep first covers its own half of the image and stores its sums, then
//! continues into the other half, adds the stored sums and selects the disparity), so every
//! row of the volume is written once and read once.
//!
//! Path costs are `u8` whenever they fit (`max cost + P2 <= 255`), else `u16` ([`PathCost`]):
//! moving the path buffers through the caches is what limits this stage.

use std::ops::{Add, Range, Sub};

use super::cost::{cost_row, SearchRange};
use super::select::{select_row, SelectScratch, SelectionRules};
use super::simd::{chunk_starts, min_of, multiversion, scalar_tail, Isa, LANES};
use super::volume::{decode, store_row, StoredRow, StoredSums, VolumeRows};

/// Row order of a sweep; it also fixes the direction of the horizontal path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Direction {
    /// Rows top to bottom, horizontal path left to right.
    Down,
    /// Rows bottom to top, horizontal path right to left.
    Up,
}

/// Smoothness penalties and path set.
#[derive(Debug, Clone, Copy)]
pub(super) struct Penalties {
    pub p1: u16,
    pub p2: u16,
    /// Also aggregate the two diagonal paths of each sweep (8 paths in total instead of 4).
    pub diagonals: bool,
}

/// Read-only inputs shared by both sweeps.
#[derive(Debug, Clone, Copy)]
pub(super) struct SweepInput<'a> {
    pub range: SearchRange,
    pub penalties: Penalties,
    pub rules: SelectionRules,
    pub census_left: &'a [u64],
    pub census_right: &'a [u64],
    /// Cost of a candidate whose right pixel is outside the image.
    pub out_of_view_cost: u8,
}

/// Element type of the path costs `L`. A path cost never exceeds `max cost + P2` (see
/// [`path_step`]), so `u8` is exact when that is at most 255.
///
/// Path costs are stored per pixel in slots of `count + 2` values:
/// `[MAX, L(0), .., L(count-1), MAX]`; the sentinels make the `d - 1` / `d + 1` neighbours
/// branch-free loads.
pub(super) trait PathCost:
    Copy + Ord + Default + Send + Add<Output = Self> + Sub<Output = Self> + From<u8> + Into<u16>
{
    const MAX: Self;
    /// Penalty as a path cost (callers guarantee that it fits).
    fn penalty(value: u16) -> Self;
    fn saturating_add(self, other: Self) -> Self;
    /// [`aggregate_row`] for this element type.
    fn aggregate_row(
        isa: Isa,
        sweep: &mut Sweep<Self>,
        range: SearchRange,
        penalties: Penalties,
        stored: Option<StoredRow>,
        row_sums: &mut [u16],
    );
}

macro_rules! path_cost {
    ($type:ty, $aggregate:ident) => {
        impl PathCost for $type {
            const MAX: Self = <$type>::MAX;
            fn penalty(value: u16) -> Self {
                value as $type
            }
            #[inline(always)]
            fn saturating_add(self, other: Self) -> Self {
                <$type>::saturating_add(self, other)
            }
            fn aggregate_row(
                isa: Isa,
                sweep: &mut Sweep<Self>,
                range: SearchRange,
                penalties: Penalties,
                stored: Option<StoredRow>,
                row_sums: &mut [u16],
            ) {
                $aggregate(isa, sweep, range, penalties, stored, row_sums);
            }
        }

        multiversion! {
            fn $aggregate(
                sweep: &mut Sweep<$type>,
                range: SearchRange,
                penalties: Penalties,
                stored: Option<StoredRow>,
                row_sums: &mut [u16],
            ) => aggregate_row::<$type>
        }
    };
}
path_cost!(u8, aggregate_row_narrow);
path_cost!(u16, aggregate_row_wide);

/// Whether path costs fit in `u8` for these penalties and the largest matching cost.
pub(super) fn narrow_path_costs(p2: u16, max_cost: u8) -> bool {
    u32::from(p2) + u32::from(max_cost) <= u32::from(u8::MAX)
}

/// One aggregation direction: path costs of the previous and the current row.
#[derive(Debug, Default)]
struct PathRows<T> {
    previous: Vec<T>,
    current: Vec<T>,
    previous_min: Vec<T>,
    current_min: Vec<T>,
}

impl<T: PathCost> PathRows<T> {
    fn reset(&mut self, width: usize, start_slot: &[T]) {
        for buffer in [&mut self.previous, &mut self.current] {
            buffer.clear();
            for _ in 0..width {
                buffer.extend_from_slice(start_slot);
            }
        }
        for mins in [&mut self.previous_min, &mut self.current_min] {
            mins.clear();
            mins.resize(width, T::default());
        }
    }

    fn advance(&mut self) {
        std::mem::swap(&mut self.previous, &mut self.current);
        std::mem::swap(&mut self.previous_min, &mut self.current_min);
    }
}

/// State and scratch of one sweep; reused across frames.
#[derive(Debug)]
pub(super) struct Sweep<T> {
    direction: Direction,
    vertical: PathRows<T>,
    from_left: PathRows<T>,
    from_right: PathRows<T>,
    horizontal_previous: Vec<T>,
    horizontal_current: Vec<T>,
    /// Slot of a path that enters the image here: all zero, so its first cost is the raw cost.
    start_slot: Vec<T>,
    costs: Vec<u8>,
    right_reversed: Vec<u64>,
    /// Sums of the current row.
    row_sums: Vec<u16>,
    select: SelectScratch,
}

impl<T: PathCost> Sweep<T> {
    pub(super) fn new(direction: Direction) -> Self {
        Self {
            direction,
            vertical: PathRows::default(),
            from_left: PathRows::default(),
            from_right: PathRows::default(),
            horizontal_previous: Vec::new(),
            horizontal_current: Vec::new(),
            start_slot: Vec::new(),
            costs: Vec::new(),
            right_reversed: Vec::new(),
            row_sums: Vec::new(),
            select: SelectScratch::default(),
        }
    }

    /// Prepares for a new frame: every path starts afresh at the sweep's first row.
    pub(super) fn reset(&mut self, range: SearchRange, diagonals: bool) {
        let SearchRange { width, count, .. } = range;
        self.start_slot.clear();
        self.start_slot.push(T::MAX);
        self.start_slot.resize(count + 1, T::default());
        self.start_slot.push(T::MAX);
        self.vertical.reset(width, &self.start_slot);
        let diagonal_width = if diagonals { width } else { 0 };
        self.from_left.reset(diagonal_width, &self.start_slot);
        self.from_right.reset(diagonal_width, &self.start_slot);
        self.horizontal_previous.clone_from(&self.start_slot);
        self.horizontal_current.clone_from(&self.start_slot);
        self.costs.resize(width * count, 0);
        self.right_reversed.resize(width, 0);
        self.row_sums.resize(width * count, 0);
        self.select.resize(range);
    }

    /// Aggregates `rows` (visited in the sweep's direction); `volume` holds exactly these rows.
    ///
    /// Without `output` (first half of the sweep) the partial sums are stored in `volume`.
    /// With `output` (`rows.len() * width`) the other sweep's sums are already stored there:
    /// they are added and the finished rows are turned into disparities.
    pub(super) fn run(
        &mut self,
        isa: Isa,
        input: &SweepInput,
        rows: Range<usize>,
        volume: VolumeRows,
        mut output: Option<&mut [f32]>,
    ) {
        let SearchRange { width, count, .. } = input.range;
        let row_len = width * count;
        for i in 0..rows.len() {
            let y = match self.direction {
                Direction::Down => rows.start + i,
                Direction::Up => rows.end - 1 - i,
            };
            let local = y - rows.start;
            let census_right = &input.census_right[y * width..][..width];
            for (reversed, &descriptor) in self
                .right_reversed
                .iter_mut()
                .zip(census_right.iter().rev())
            {
                *reversed = descriptor;
            }
            cost_row(
                isa,
                input.range,
                &input.census_left[y * width..][..width],
                &self.right_reversed,
                input.out_of_view_cost,
                &mut self.costs,
            );
            let codes = &mut volume.codes[local * row_len..][..row_len];
            let minima = &mut volume.minima[local * width..][..width];
            // Sums are accumulated in a cache-resident row buffer; the volume row is only
            // written once (first half) or read once (second half).
            let mut row_sums = std::mem::take(&mut self.row_sums);
            match output.as_deref_mut() {
                None => {
                    let (range, penalties) = (input.range, input.penalties);
                    T::aggregate_row(isa, self, range, penalties, None, &mut row_sums);
                    store_row(isa, &row_sums, count, codes, minima);
                }
                Some(output) => {
                    let stored = Some(StoredRow { codes, minima });
                    let (range, penalties) = (input.range, input.penalties);
                    T::aggregate_row(isa, self, range, penalties, stored, &mut row_sums);
                    let out_row = &mut output[local * width..][..width];
                    let (range, rules, scratch) = (input.range, input.rules, &mut self.select);
                    select_row(isa, range, rules, &row_sums, scratch, out_row);
                }
            }
            self.row_sums = row_sums;
        }
    }
}

/// Runs every path of the sweep through one row and writes the sum of their costs, plus
/// `stored` (the other sweep's sums) if given, to `row_sums`.
#[inline(always)]
fn aggregate_row<T: PathCost>(
    sweep: &mut Sweep<T>,
    range: SearchRange,
    penalties: Penalties,
    stored: Option<StoredRow>,
    row_sums: &mut [u16],
) {
    let SearchRange { width, count, .. } = range;
    let slot_len = count + 2;
    let Penalties { p1, p2, diagonals } = penalties;
    let (p1, p2) = (T::penalty(p1), T::penalty(p2));
    let Sweep {
        direction,
        vertical,
        from_left,
        from_right,
        horizontal_previous,
        horizontal_current,
        start_slot,
        costs,
        ..
    } = sweep;
    horizontal_previous.copy_from_slice(start_slot);
    let mut horizontal_min = T::default();
    for i in 0..width {
        let x = match direction {
            Direction::Down => i,
            Direction::Up => width - 1 - i,
        };
        let cost = &costs[x * count..][..count];
        let sums = &mut row_sums[x * count..][..count];
        let mode = match stored {
            None => Sum::Start,
            Some(stored) => Sum::Resume(stored.pixel(x, count)),
        };
        let slot = x * slot_len..(x + 1) * slot_len;
        let vertical_previous = &vertical.previous[slot.clone()];
        let vertical_current = &mut vertical.current[slot.clone()];
        let previous_mins;
        [horizontal_min, vertical.current_min[x]] = if diagonals {
            // Diagonal paths arrive from the previous row's neighbours; at the image
            // border they start afresh.
            let (left_previous, left_min) = match x.checked_sub(1) {
                Some(left) => (
                    &from_left.previous[slot.start - slot_len..slot.start],
                    from_left.previous_min[left],
                ),
                None => (&start_slot[..], T::default()),
            };
            let (right_previous, right_min) = if x + 1 < width {
                (
                    &from_right.previous[slot.end..slot.end + slot_len],
                    from_right.previous_min[x + 1],
                )
            } else {
                (&start_slot[..], T::default())
            };
            previous_mins = [
                horizontal_min,
                vertical.previous_min[x],
                left_min,
                right_min,
            ];
            let [horizontal, vertical, left, right] = path_step(
                cost,
                [
                    horizontal_previous,
                    vertical_previous,
                    left_previous,
                    right_previous,
                ],
                previous_mins,
                [
                    &mut horizontal_current[..],
                    vertical_current,
                    &mut from_left.current[slot.clone()],
                    &mut from_right.current[slot.clone()],
                ],
                sums,
                mode,
                p1,
                p2,
            );
            from_left.current_min[x] = left;
            from_right.current_min[x] = right;
            [horizontal, vertical]
        } else {
            path_step(
                cost,
                [horizontal_previous, vertical_previous],
                [horizontal_min, vertical.previous_min[x]],
                [&mut horizontal_current[..], vertical_current],
                sums,
                mode,
                p1,
                p2,
            )
        };
        std::mem::swap(horizontal_previous, horizontal_current);
    }
    vertical.advance();
    if diagonals {
        from_left.advance();
        from_right.advance();
    }
}

/// How a path step combines its costs with the running per-pixel sums.
#[derive(Debug, Clone, Copy)]
enum Sum<'a> {
    /// `sums = total` (row whose other sweep has not run yet).
    Start,
    /// `sums = stored + total` (row whose other sweep's sums are `stored`).
    Resume(StoredSums<'a>),
}

/// One step of the SGM recurrence for `PATHS` paths at one pixel:
/// `L(d) = C(d) + min(Lp(d), Lp(d-1) + P1, Lp(d+1) + P1, min Lp + P2) - min Lp`.
/// `previous` / `current` are slots with sentinels; the total over the paths goes into
/// `sums` as `mode` says. Returns `min L` of each path.
///
/// All paths of a pixel are done in one pass so the costs are loaded and the sums written
/// once. Bounds: `L <= max cost + P2`, so with `P2 <= MAX_P2` neither `L` nor the sum of 8
/// paths overflows `u16`, and `L - min Lp` never underflows (every candidate is `>= min Lp`).
#[inline(always)]
#[allow(clippy::too_many_arguments)] // the operands of one hot call; a struct would obscure it
fn path_step<T: PathCost, const PATHS: usize>(
    cost: &[u8],
    previous: [&[T]; PATHS],
    previous_min: [T; PATHS],
    current: [&mut [T]; PATHS],
    sums: &mut [u16],
    mode: Sum,
    p1: T,
    p2: T,
) -> [T; PATHS] {
    let count = cost.len();
    let sums = &mut sums[..count];
    // (No `array::map` here: it is not reliably inlined into the feature-enabled caller.)

    // Fixed-size chunks computed into local arrays: vector code of full width whatever the
    // runtime `count`, and no aliasing question between the slices for LLVM. (Slicing each
    // chunk first gives constant lengths, so no bounds checks remain in the loops.)
    let mut lane_min = [[T::MAX; LANES]; PATHS];
    for base in chunk_starts(count) {
        let cost = &cost[base..base + LANES];
        let mut total = [0u16; LANES];
        for path in 0..PATHS {
            let window = &previous[path][base..base + LANES + 2];
            let (min, jump) = (previous_min[path], previous_min[path].saturating_add(p2));
            let mut values = [T::default(); LANES];
            for (i, value) in values.iter_mut().enumerate() {
                let neighbours = [window[i], window[i + 1], window[i + 2]];
                *value = recurrence(cost[i], neighbours, min, p1, jump);
            }
            current[path][base + 1..base + 1 + LANES].copy_from_slice(&values);
            for ((sum, min), &value) in total.iter_mut().zip(&mut lane_min[path]).zip(&values) {
                *sum += value.into();
                *min = (*min).min(value);
            }
        }
        mode.combine(base, &total, &mut sums[base..base + LANES]);
    }
    let mut mins = [T::MAX; PATHS];
    for path in 0..PATHS {
        mins[path] = min_of(T::MAX, &lane_min[path]);
    }
    for d in scalar_tail(count)..count {
        let mut total = 0;
        for path in 0..PATHS {
            let window = &previous[path][d..d + 3];
            let (min, jump) = (previous_min[path], previous_min[path].saturating_add(p2));
            let value = recurrence(cost[d], [window[0], window[1], window[2]], min, p1, jump);
            current[path][d + 1] = value;
            total += value.into();
            mins[path] = mins[path].min(value);
        }
        mode.combine(d, &[total], &mut sums[d..d + 1]);
    }
    mins
}

impl Sum<'_> {
    /// Writes `totals` (path costs of disparities `first..`) into `sums` as the mode says.
    #[inline(always)]
    fn combine<const N: usize>(self, first: usize, totals: &[u16; N], sums: &mut [u16]) {
        match self {
            Self::Start => sums.copy_from_slice(totals),
            Self::Resume(stored) => {
                // Through a local array: LLVM cannot tell that the stored codes and `sums`
                // are disjoint and would otherwise emit scalar code.
                let mut combined = [0; N];
                let codes = &stored.codes[first..first + N];
                for ((sum, &code), &total) in combined.iter_mut().zip(codes).zip(totals) {
                    *sum = stored.minimum + decode(code) + total;
                }
                sums.copy_from_slice(&combined);
            }
        }
    }
}

/// `L(d)` from the raw cost and `Lp(d - 1), Lp(d), Lp(d + 1)`; `jump = min Lp + P2`
/// (saturated: when it saturates, `Lp(d) <= max cost + P2` is the smaller term anyway).
#[inline(always)]
fn recurrence<T: PathCost>(
    cost: u8,
    [below, here, above]: [T; 3],
    previous_min: T,
    p1: T,
    jump: T,
) -> T {
    let smooth = here
        .min(below.saturating_add(p1))
        .min(above.saturating_add(p1))
        .min(jump);
    T::from(cost) + (smooth - previous_min)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SENTINEL: u16 = u16::MAX;

    /// Direct evaluation of the recurrence with `i32`, as the oracle for `path_step`.
    fn step_reference(cost: &[u8], previous: &[i32], p1: i32, p2: i32) -> Vec<i32> {
        let previous_min = previous.iter().copied().min().unwrap();
        (0..cost.len())
            .map(|d| {
                let mut best = previous[d].min(previous_min + p2);
                if d > 0 {
                    best = best.min(previous[d - 1] + p1);
                }
                if d + 1 < cost.len() {
                    best = best.min(previous[d + 1] + p1);
                }
                i32::from(cost[d]) + best - previous_min
            })
            .collect()
    }

    fn slot_of(values: &[i32]) -> Vec<u16> {
        let mut slot = vec![SENTINEL];
        slot.extend(values.iter().map(|&v| v as u16));
        slot.push(SENTINEL);
        slot
    }

    #[test]
    fn path_step_matches_recurrence() {
        // 70 disparities: two full chunks plus one overlapping the second.
        let count = 70;
        let mut previous: Vec<i32> = (0..count).map(|d| ((d * 37 + 11) % 150) as i32).collect();
        let mut slot = slot_of(&previous);
        let mut sums = vec![0u16; count];
        for step in 0..5 {
            let cost: Vec<u8> = (0..count)
                .map(|d| ((d * 13 + step * 7) % 62) as u8)
                .collect();
            let expected = step_reference(&cost, &previous, 8, 96);
            let mut next = vec![SENTINEL; count + 2];
            // Stored sums `5 + code` (codes below the exact limit decode to themselves).
            let codes: Vec<u8> = (0..count).map(|d| (d * 3 % 150) as u8).collect();
            let before: Vec<u16> = codes.iter().map(|&c| 5 + u16::from(c)).collect();
            let stored = StoredSums {
                codes: &codes,
                minimum: 5,
            };
            let previous_min = previous.iter().copied().min().unwrap() as u16;
            let [min] = path_step(
                &cost,
                [&slot],
                [previous_min],
                [&mut next],
                &mut sums,
                Sum::Resume(stored),
                8,
                96,
            );
            let got: Vec<i32> = next[1..=count].iter().map(|&v| i32::from(v)).collect();
            assert_eq!(got, expected);
            assert_eq!(i32::from(min), *expected.iter().min().unwrap());
            for d in 0..count {
                assert_eq!(i32::from(sums[d]), i32::from(before[d]) + expected[d]);
            }
            assert_eq!((next[0], next[count + 1]), (SENTINEL, SENTINEL));
            previous = expected;
            slot = next;
        }
    }

    #[test]
    fn paths_are_independent_and_summed() {
        let count = 40;
        let cost: Vec<u8> = (0..count).map(|d| ((d * 29) % 60) as u8).collect();
        let a: Vec<i32> = (0..count).map(|d| ((d * 7) % 90) as i32).collect();
        let b: Vec<i32> = (0..count).map(|d| (200 - d * 3) as i32).collect();
        let (mut next_a, mut next_b) = (vec![SENTINEL; count + 2], vec![SENTINEL; count + 2]);
        let mut sums = vec![0u16; count];
        let mins = path_step(
            &cost,
            [&slot_of(&a), &slot_of(&b)],
            [0, 83], // the minima of `a` and `b`
            [&mut next_a, &mut next_b],
            &mut sums,
            Sum::Start,
            5,
            50,
        );
        let (expected_a, expected_b) = (
            step_reference(&cost, &a, 5, 50),
            step_reference(&cost, &b, 5, 50),
        );
        assert_eq!(
            mins.map(i32::from),
            [
                *expected_a.iter().min().unwrap(),
                *expected_b.iter().min().unwrap()
            ]
        );
        for d in 0..count {
            assert_eq!(i32::from(next_a[d + 1]), expected_a[d]);
            assert_eq!(i32::from(sums[d]), expected_a[d] + expected_b[d]);
        }
    }

    #[test]
    fn narrow_and_wide_path_costs_agree() {
        // P2 = 100 with costs below 62: every path cost fits in u8.
        assert!(narrow_path_costs(100, 62) && !narrow_path_costs(200, 62));
        let count = 45;
        let mut wide: Vec<u16> = vec![SENTINEL];
        wide.extend((0..count).map(|d| ((d * 41) % 160) as u16));
        wide.push(SENTINEL);
        let narrow: Vec<u8> = wide.iter().map(|&v| v.min(255) as u8).collect();
        let min = *wide[1..=count].iter().min().unwrap();
        for step in 0..3 {
            let cost: Vec<u8> = (0..count)
                .map(|d| ((d * 17 + step * 5) % 62) as u8)
                .collect();
            let (mut next_wide, mut next_narrow) =
                (vec![SENTINEL; count + 2], vec![255u8; count + 2]);
            let (mut sums_wide, mut sums_narrow) = (vec![0u16; count], vec![0u16; count]);
            let [min_wide] = path_step(
                &cost,
                [&wide],
                [min],
                [&mut next_wide],
                &mut sums_wide,
                Sum::Start,
                9,
                100,
            );
            let [min_narrow] = path_step(
                &cost,
                [&narrow],
                [min as u8],
                [&mut next_narrow],
                &mut sums_narrow,
                Sum::Start,
                9,
                100,
            );
            assert_eq!(sums_wide, sums_narrow);
            assert_eq!(min_wide, u16::from(min_narrow));
        }
    }

    #[test]
    fn start_slot_passes_raw_cost() {
        let cost = [5u8, 0, 62, 3];
        let start = [SENTINEL, 0, 0, 0, 0, SENTINEL];
        let mut next = [SENTINEL; 6];
        let mut sums = [0u16; 4];
        let [min] = path_step(
            &cost,
            [&start],
            [0],
            [&mut next],
            &mut sums,
            Sum::Start,
            10,
            100,
        );
        assert_eq!(sums, [5, 0, 62, 3]);
        assert_eq!(min, 0);
    }
}
