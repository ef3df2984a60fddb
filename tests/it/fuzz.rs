//! Byte-level fuzzing of what clients send and what the service reads back
//! (issue 14): real inputs — a PNG image and a 16-bit disparity PNG, a stored
//! spatiogram blob, an index record, a frame's meta JSON and an export document —
//! mutated (bytes overwritten, the input cut short, a run spliced from elsewhere)
//! for a bounded number of cases each. Every case must end in a value or an
//! error, never a panic or an abort; errors must name a field.

use std::io::Cursor;

use landmark_registry::spatiogram::{screened::stand_in, Prepared, Screen, ScreenParams};
use landmark_registry::vision::{decode_map, decode_rgb, DecodeLimits, MapKind};
use landmark_registry::wire::index_record::{decode_index_record, encode_index_record};
use landmark_registry::wire::json::ExportDocument;
use landmark_registry::wire::meta::{parse_json, FrameMeta};
use landmark_registry::wire::{decode_spatiogram_blob, encode_spatiogram_blob};
use proptest::prelude::*;

/// `base` with bytes overwritten at `edits` (positions taken modulo its length),
/// then a run of `splice` copied over a random place, then cut to `cut`.
fn mutate(
    base: &[u8],
    edits: &[(usize, u8)],
    splice: Option<(usize, usize, usize)>,
    cut: Option<usize>,
) -> Vec<u8> {
    let mut out = base.to_vec();
    if out.is_empty() {
        return out;
    }
    for &(at, byte) in edits {
        let n = out.len();
        out[at % n] = byte;
    }
    if let Some((from, to, len)) = splice {
        let n = out.len();
        let (from, to) = (from % n, to % n);
        let len = len % 64;
        let run: Vec<u8> = out[from..(from + len).min(n)].to_vec();
        for (i, b) in run.into_iter().enumerate() {
            if to + i < n {
                out[to + i] = b;
            }
        }
    }
    if let Some(cut) = cut {
        let n = out.len();
        out.truncate(cut % (n + 1));
    }
    out
}

fn png_rgb(width: u32, height: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(width, height, |x, y| {
        image::Rgb([
            (x * 7 % 256) as u8,
            (y * 5 % 256) as u8,
            ((x + y) % 256) as u8,
        ])
    });
    let mut out = Vec::new();
    img.write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

fn png_disparity(width: u32, height: u32) -> Vec<u8> {
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(width, height, |x, _| {
        image::Luma([(20 + x % 30) as u16 * 256])
    });
    let mut out = Vec::new();
    img.write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

const META: &str = r#"{"camera": {"fx": 500, "fy": 500, "cx": 31.5, "cy": 23.5, "baseline_m": 0.12, "width": 64, "height": 48},
 "window": {"x": 8, "y": 8, "w": 40, "h": 30}, "robot_id": "rover-1", "sensor_id": "rover-1-stereo",
 "mode": "auto", "observation_id": "rover-1-000042", "params": {"recipe": "paper"}}"#;

fn edits() -> impl Strategy<Value = Vec<(usize, u8)>> {
    proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6)
}

fn splice() -> impl Strategy<Value = Option<(usize, usize, usize)>> {
    proptest::option::of((any::<usize>(), any::<usize>(), any::<usize>()))
}

fn cut() -> impl Strategy<Value = Option<usize>> {
    proptest::option::weighted(0.3, any::<usize>())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn images_decode_or_refuse_naming_the_field(e in edits(), s in splice(), c in cut()) {
        let limits = DecodeLimits::default();
        let bytes = mutate(&png_rgb(64, 48), &e, s, c);
        if let Err(err) = decode_rgb("frame.left", &bytes, &limits) {
            prop_assert!(err.to_string().contains("frame.left"), "{err}");
        }
        let map = mutate(&png_disparity(64, 48), &e, s, c);
        if let Err(err) = decode_map(MapKind::Disparity, "frame.disparity", &map, 64, 48, &limits) {
            prop_assert!(err.to_string().contains("frame.disparity"), "{err}");
        }
    }

    #[test]
    fn stored_blobs_and_index_records_decode_or_refuse(e in edits(), s in splice(), c in cut()) {
        let spatiogram = synth::random::single_gaussian(7, 8);
        let blob = mutate(&encode_spatiogram_blob(&spatiogram), &e, s, c);
        let _ = decode_spatiogram_blob(&blob);
        let screen = Screen::new(&spatiogram, &Prepared::new(&spatiogram), &ScreenParams::default());
        let record = mutate(&encode_index_record(&stand_in(&spatiogram), &screen), &e, s, c);
        // a record that decodes is usable: its stand-in can be prepared
        if let Some((stand_in, _)) = decode_index_record(&record) {
            let _ = Prepared::new(&stand_in);
        }
    }

    #[test]
    fn frame_meta_and_export_documents_parse_or_refuse_naming_the_field(e in edits(), s in splice(), c in cut()) {
        let meta = mutate(META.as_bytes(), &e, s, c);
        if let Err(err) = parse_json::<FrameMeta>("meta", &meta) {
            prop_assert!(err.to_string().starts_with("meta"), "{err}");
        }
        let doc = serde_json::json!({
            "format": "landmark-registry/export-v1", "exported_at": "2026-12-17T00:00:00Z",
            "landmarks": [{"landmark_id": "a", "label": "x", "aspects": []}]
        })
        .to_string();
        let doc = mutate(doc.as_bytes(), &e, s, c);
        let _ = parse_json::<ExportDocument>("document", &doc);
    }
}
