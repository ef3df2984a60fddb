//! Fusing aspects into an entry at a cost bounded by the entry, not its history
//! (SPEC §7), and rebuilding an entry from its aspects exactly as it was built.
//!
//! An entry is the fold of its in-entry aspects in the order they came (ids are
//! time-ordered): each one placed in the landmark frame by its yaw and its
//! registration offset, pooled with the entry's bounded mixture and reduced to
//! the bound again (`spatiogram::fold`). Placement:
//! - while an entry is young (fewer than [`JOINT_REGISTRATION`] aspects) every
//!   new aspect registers them all again jointly (the least squares over every
//!   pair, as batch fusion does): at most that many are read;
//! - after that a new aspect is registered against the views nearest its yaw
//!   ([`REGISTRATION_NEIGHBOURS`] on each side, their offsets as stored) and
//!   folded into the stored entry.
//!
//! An estimated yaw that is ambiguous (its peak beats the best one ≥ 30° away
//! by less than `hold_yaw_below`: the flip of a symmetric landmark) is not
//! written in as if it were certain: the aspect is stored, held out of the
//! mixture, and estimated again once the entry has grown by a quarter
//! ([`HELD_PER_FUSION`] at most per fusion), joining when it is no longer ambiguous.

use crate::domain::{AspectInfo, YawSource};
use crate::spatiogram::{
    fold, fold_all, register_one, register_set, Aspect, FusionParams, Placed, Spatiogram,
};
use crate::store::{AspectRow, LandmarkRow};

use super::error::{RegistryError, Result};
use super::geometry::azimuth_from_map;
use super::index::{compile, screen_params};
use super::ingest::NewAspect;
use super::{blocking, Registry};

/// An entry's first aspects, registered jointly each time one joins.
pub const JOINT_REGISTRATION: usize = 8;

/// Views on each side of a new aspect's yaw it is registered against once the
/// entry is past its joint registration.
pub const REGISTRATION_NEIGHBOURS: u32 = 1;

/// Held-out aspects estimated again per fusion at most.
pub const HELD_PER_FUSION: u32 = 2;

fn aspect_of(row: &AspectRow) -> Aspect<'_> {
    Aspect {
        spatiogram: &row.spatiogram,
        yaw: row.info.view_yaw_deg.to_radians(),
        anchored: row.info.anchored,
    }
}

fn placed_of(row: &AspectRow) -> Placed<'_> {
    Placed {
        spatiogram: &row.spatiogram,
        yaw: row.info.view_yaw_deg.to_radians(),
        offset_m: row.info.placement.offset_m,
    }
}

/// The entry of `rows` (an entry's in-entry aspects, in the order they came):
/// the first [`JOINT_REGISTRATION`] registered jointly (their offsets are set
/// here), the others at their stored offsets.
pub fn rebuild_entry(rows: &mut [AspectRow], params: &FusionParams) -> Result<Spatiogram> {
    let head = rows.len().min(JOINT_REGISTRATION);
    if let Some(registration) = &params.registration {
        let aspects: Vec<Aspect<'_>> = rows[..head].iter().map(aspect_of).collect();
        let offsets = register_set(&aspects, registration)?;
        for (row, offset) in rows[..head].iter_mut().zip(offsets) {
            row.info.placement.offset_m = offset;
        }
    }
    let placed: Vec<Placed<'_>> = rows.iter().map(placed_of).collect();
    Ok(fold_all(&placed, params)?)
}

/// An entry rebuilt from all of a landmark's aspects (`rows`, in the order they
/// came): the in-entry ones as [`rebuild_entry`] folds them, the held-out ones
/// left out. With none in the entry the first joins it (its yaw then defines
/// the frame). Placements are updated in `rows`; the count in the entry with
/// the descriptor.
pub fn rebuild_all(rows: &mut [AspectRow], params: &FusionParams) -> Result<(Spatiogram, i64)> {
    if !rows.iter().any(|r| r.info.placement.in_entry) {
        if let Some(first) = rows.first_mut() {
            first.info.placement.in_entry = true;
        }
    }
    let mut inside: Vec<AspectRow> = rows
        .iter()
        .filter(|r| r.info.placement.in_entry)
        .cloned()
        .collect();
    let descriptor = rebuild_entry(&mut inside, params)?;
    let mut placed = inside.iter();
    for row in rows.iter_mut().filter(|r| r.info.placement.in_entry) {
        row.info.placement = placed.next().expect("one per in-entry row").info.placement;
    }
    Ok((descriptor, inside.len() as i64))
}

/// `row` registered against `neighbours` (in-entry aspects near its yaw, their
/// offsets fixed), then folded into `entry`; its offset is set here.
pub fn fold_registered(
    entry: &Spatiogram,
    row: &mut AspectRow,
    neighbours: &[AspectRow],
    params: &FusionParams,
) -> Result<Spatiogram> {
    if let Some(registration) = &params.registration {
        let placed: Vec<(Aspect<'_>, [f64; 2])> = neighbours
            .iter()
            .map(|n| (aspect_of(n), n.info.placement.offset_m))
            .collect();
        row.info.placement.offset_m =
            register_one(&aspect_of(row), &placed, registration)?.unwrap_or([0.0, 0.0]);
    }
    Ok(fold(Some(entry), placed_of(row), params)?)
}

/// An entry while a fusion changes it: its descriptor, how many aspects it
/// holds, and those admitted by this fusion before it commits.
pub(super) struct Entry {
    pub id: String,
    pub descriptor: Spatiogram,
    pub count: i64,
    /// The entry was past its joint registration before this fusion.
    sequential: bool,
    pending: Vec<AspectRow>,
}

impl Entry {
    pub fn of(row: &LandmarkRow) -> Self {
        Self {
            id: row.id.clone(),
            descriptor: row.descriptor.clone(),
            count: row.entry_aspects,
            sequential: row.entry_aspects as usize >= JOINT_REGISTRATION,
            pending: Vec::new(),
        }
    }
}

impl Registry {
    /// The yaw of a new aspect of `landmark_id` when it is known without a
    /// search: given, or from the robot's pose when the entry follows the map's
    /// axes.
    pub(super) async fn known_yaw(
        &self,
        landmark_id: &str,
        aspect: &NewAspect,
        view_yaw_deg: Option<f64>,
    ) -> Result<Option<(f64, YawSource)>> {
        if let Some(y) = view_yaw_deg {
            return Ok(Some((y, YawSource::Given)));
        }
        let Some(pose) = aspect.provenance.pose else {
            return Ok(None);
        };
        let frame =
            self.store
                .map_frame(landmark_id)
                .await?
                .ok_or_else(|| RegistryError::NotFound {
                    what: "landmark",
                    id: landmark_id.to_string(),
                })?;
        Ok(match frame {
            (true, Some(p)) => Some((
                azimuth_from_map([pose.x, pose.y], [p[0], p[1]]).to_degrees(),
                YawSource::Pose,
            )),
            _ => None,
        })
    }

    /// Put `row` into `entry`: registered (jointly with the entry's first aspects
    /// while it is young, else against its views nearest in yaw) and folded in.
    /// Stored aspects whose placement changed are added to `placed`.
    pub(super) async fn admit(
        &self,
        entry: &mut Entry,
        row: &mut AspectRow,
        placed: &mut Vec<AspectInfo>,
    ) -> Result<()> {
        let params = self.config.fusion;
        row.info.placement.in_entry = true;
        if (entry.count as usize) < JOINT_REGISTRATION {
            let mut rows = self
                .store
                .first_in_entry(&entry.id, JOINT_REGISTRATION as u32)
                .await?;
            rows.extend(entry.pending.iter().cloned());
            rows.push(row.clone());
            let stored = rows.len() - 1 - entry.pending.len();
            let (descriptor, rows) = blocking(move || {
                let descriptor = rebuild_entry(&mut rows, &params)?;
                Ok((descriptor, rows))
            })
            .await?;
            for r in &rows[..stored] {
                placed.push(r.info.clone());
            }
            *row = rows.last().expect("the new row is there").clone();
            entry.descriptor = descriptor;
        } else {
            let mut neighbours = self
                .store
                .nearest_in_entry(&entry.id, row.info.view_yaw_deg, REGISTRATION_NEIGHBOURS)
                .await?;
            neighbours.extend(entry.pending.iter().cloned());
            let (current, mut moved) = (entry.descriptor.clone(), row.clone());
            let (descriptor, moved) = blocking(move || {
                let descriptor = fold_registered(&current, &mut moved, &neighbours, &params)?;
                Ok((descriptor, moved))
            })
            .await?;
            *row = moved;
            entry.descriptor = descriptor;
        }
        entry.count += 1;
        entry.pending.push(row.clone());
        Ok(())
    }

    /// Estimate again the held-out aspects due (the entry has grown since they
    /// were last tried; [`HELD_PER_FUSION`] at most) against the entry as it now
    /// is, and admit those no longer ambiguous. Only once the entry is past its
    /// joint registration, so the stored neighbours' offsets are final.
    pub(super) async fn recheck_held(
        &self,
        entry: &mut Entry,
        placed: &mut Vec<AspectInfo>,
    ) -> Result<()> {
        if !entry.sequential {
            return Ok(());
        }
        let due = self
            .store
            .held_aspects_due(&entry.id, entry.count, HELD_PER_FUSION)
            .await?;
        // the entry compiled once, and again only after an admission changed it
        let mut compiled = None;
        for mut held in due {
            if compiled.is_none() {
                let (descriptor, screen) = (entry.descriptor.clone(), screen_params());
                compiled = Some(blocking(move || Ok(compile(&descriptor, &screen))).await?);
            }
            let against = compiled.as_ref().expect("compiled above");
            let estimate = self.estimate_against_compiled(&held.spatiogram, against)?;
            held.info.placement.checked_entry_aspects = entry.count;
            held.info.placement.yaw_confidence = Some(estimate.confidence);
            if estimate.confidence >= self.config.hold_yaw_below {
                held.info.view_yaw_deg = estimate.yaw_deg;
                self.admit(entry, &mut held, placed).await?;
                compiled = None;
            }
            placed.push(held.info);
        }
        Ok(())
    }
}
