//! `curate`: an admin's fixes to the map on a running server (delete one
//! aspect, move one to another landmark or a new one, merge two landmarks),
//! each answered with the entries it left.

use super::table::Table;
use super::{rpc, ClientArgs, Error};
use crate::wire::pb;

#[derive(clap::Args, Debug)]
pub struct CurateArgs {
    #[command(flatten)]
    pub client: ClientArgs,
    #[command(subcommand)]
    pub change: Change,
}

#[derive(clap::Subcommand, Debug)]
pub enum Change {
    /// Remove one aspect and rebuild its landmark (its last aspect removes it).
    DeleteAspect {
        /// The landmark the aspect is in.
        landmark: String,
        /// The aspect's id (`show LANDMARK` lists them).
        aspect: String,
    },
    /// Move one aspect into another landmark (`--to`, its yaw estimated there)
    /// or into a new one.
    MoveAspect {
        /// The landmark the aspect is in.
        landmark: String,
        /// The aspect's id (`show LANDMARK` lists them).
        aspect: String,
        /// The landmark it joins [default: a new one].
        #[arg(long)]
        to: Option<String>,
        /// The label of the landmark it joins (a new one's default: the one it leaves).
        #[arg(long)]
        label: Option<String>,
    },
    /// Merge landmark FROM into INTO: FROM's aspects join INTO, FROM's id
    /// becomes an alias.
    Merge {
        /// The landmark that stays.
        into: String,
        /// The landmark whose aspects join it; it is removed.
        from: String,
    },
}

pub async fn curate(a: CurateArgs) -> Result<(), Error> {
    let mut c = a.client.connect().await?;
    let r = match a.change {
        Change::DeleteAspect { landmark, aspect } => rpc(c
            .admin
            .delete_aspect(pb::DeleteAspectRequest {
                landmark_id: landmark,
                aspect_id: aspect,
            })
            .await)?,
        Change::MoveAspect {
            landmark,
            aspect,
            to,
            label,
        } => rpc(c
            .admin
            .move_aspect(pb::MoveAspectRequest {
                landmark_id: landmark,
                aspect_id: aspect,
                to_landmark_id: to.unwrap_or_default(),
                label,
            })
            .await)?,
        Change::Merge { into, from } => rpc(c
            .admin
            .merge_landmarks(pb::MergeLandmarksRequest {
                landmark_id: into,
                from_landmark_id: from,
            })
            .await)?,
    };
    print!("{}", curation_table(&r));
    Ok(())
}

/// The entries a curation left, one row each, then what it removed and the
/// yaw it gave.
fn curation_table(r: &pb::CurationResponse) -> String {
    let mut table = Table::new(["landmark", "label", "aspects", "in entry", "version"]);
    for l in &r.landmarks {
        table.row([
            l.landmark_id.clone(),
            l.label.clone(),
            l.aspects.to_string(),
            l.entry_aspects.to_string(),
            l.version.to_string(),
        ]);
    }
    let mut out = table.render();
    for id in &r.deleted_landmark_ids {
        out.push_str(&format!("removed landmark {id}\n"));
    }
    if let Some(yaw) = r.yaw_deg {
        let confidence = r
            .yaw_confidence
            .map(|c| format!(" (confidence {c:.3})"))
            .unwrap_or_default();
        out.push_str(&format!("yaw {yaw:.1}°{confidence}\n"));
    }
    out
}
