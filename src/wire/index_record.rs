//! The stored form of what the query index derives from a landmark's descriptor
//! (its stand-in and its screen), so start-up reads it instead of recomputing it.
//! A cache of a pure function: a record that does not decode, or whose format or
//! version is not the current one, is recomputed from the descriptor.
//!
//! Layout (little-endian): stand-in blob length (u32) and blob (the spatiogram
//! blob format), scheme length (u16) and name, then channel ends, bins (index
//! u16, cs f32, √n f32, column sum f32, cells end u32), cells (slab u8, value f32) and
//! self-similarities (f64), each as a u32 count and its items.

use crate::spatiogram::{Screen, ScreenBin, Spatiogram};

use super::reader::Reader;
use super::spatiogram::{decode_spatiogram_blob, encode_spatiogram_blob};

/// Bumped whenever the layout, the screen or the stand-in changes meaning.
/// 2: bins carry √n (the colour-weighted measure's bound).
pub const INDEX_RECORD_FORMAT: i64 = 2;

pub fn encode_index_record(stand_in: &Spatiogram, screen: &Screen) -> Vec<u8> {
    let (scheme, bin_ends, bins, cells, self_rho) = screen.parts();
    let blob = encode_spatiogram_blob(stand_in);
    let mut out = Vec::with_capacity(blob.len() + 16 + bins.len() * 18 + cells.len() * 5);
    out.extend_from_slice(&(blob.len() as u32).to_le_bytes());
    out.extend_from_slice(&blob);
    out.extend_from_slice(&(scheme.len() as u16).to_le_bytes());
    out.extend_from_slice(scheme.as_bytes());
    out.extend_from_slice(&(bin_ends.len() as u32).to_le_bytes());
    for e in bin_ends {
        out.extend_from_slice(&e.to_le_bytes());
    }
    out.extend_from_slice(&(bins.len() as u32).to_le_bytes());
    for b in bins {
        out.extend_from_slice(&b.index.to_le_bytes());
        out.extend_from_slice(&b.cs.to_le_bytes());
        out.extend_from_slice(&b.sqrt_n.to_le_bytes());
        out.extend_from_slice(&b.column_sum.to_le_bytes());
        out.extend_from_slice(&b.cells_end.to_le_bytes());
    }
    out.extend_from_slice(&(cells.len() as u32).to_le_bytes());
    for (slab, value) in cells {
        out.push(*slab);
        out.extend_from_slice(&value.to_le_bytes());
    }
    out.extend_from_slice(&(self_rho.len() as u32).to_le_bytes());
    for v in self_rho {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// The stand-in and screen of a record; `None` if it is damaged in any way.
pub fn decode_index_record(bytes: &[u8]) -> Option<(Spatiogram, Screen)> {
    let mut r = Reader::new(bytes);
    let blob_len = r.u32()? as usize;
    let stand_in = decode_spatiogram_blob(r.take(blob_len)?).ok()?;
    let scheme_len = usize::from(r.u16()?);
    let scheme = std::str::from_utf8(r.take(scheme_len)?).ok()?.to_string();
    let bin_ends = r.list(4, |r| r.u32())?;
    let bins = r.list(18, |r| {
        Some(ScreenBin {
            index: r.u16()?,
            cs: r.f32()?,
            sqrt_n: r.f32()?,
            column_sum: r.f32()?,
            cells_end: r.u32()?,
        })
    })?;
    let cells = r.list(5, |r| Some((r.take(1)?[0], r.f32()?)))?;
    let self_rho = r.list(8, |r| r.f64())?;
    if !r.is_empty() || scheme != stand_in.scheme().name() {
        return None;
    }
    let screen = Screen::from_parts(scheme, bin_ends, bins, cells, self_rho)?;
    Some((stand_in, screen))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatiogram::{screened::stand_in, Prepared, ScreenParams};

    #[test]
    fn a_record_round_trips_and_damage_is_refused() {
        let s = synth::random::single_gaussian(3, 8);
        let screen = Screen::new(&s, &Prepared::new(&s), &ScreenParams::default());
        let record = encode_index_record(&stand_in(&s), &screen);
        let (back, screen_back) = decode_index_record(&record).unwrap();
        assert_eq!(back, stand_in(&s));
        assert_eq!(screen_back, screen);
        for cut in [0, 1, 10, record.len() / 2, record.len() - 1] {
            assert!(
                decode_index_record(&record[..cut]).is_none(),
                "cut at {cut}"
            );
        }
        let mut longer = record;
        longer.push(0);
        assert!(decode_index_record(&longer).is_none());
    }
}
