//! Byte-level fuzzing of what clients send and what the service reads back
//! (issue 14): real inputs — a PNG image and a 16-bit disparity PNG, a stored
//! spatiogram blob, an index record, a frame's meta JSON and an export document —
//! mutated (bytes overwritten, the input cut short, a run spliced from elsewhere)
//! for a bounded number of cases each. Every case must end in a value or an
//! error, never a panic or an abort; errors must name a field; and what decodes
//! must round-trip (encoded again, it decodes to itself). Each unmutated input
//! decodes to what was encoded, so the success path is taken.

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

/// A frame's meta with every kind of field: camera, window, provenance (flattened),
/// ingest fields, params, and query options (flattened).
const META: &str = r#"{"camera": {"fx": 500, "fy": 500, "cx": 31.5, "cy": 23.5, "baseline_m": 0.12, "width": 64, "height": 48},
 "window": {"x": 8, "y": 8, "w": 40, "h": 30}, "robot_id": "rover-1", "sensor_id": "rover-1-stereo",
 "pose": {"x": 1.5, "y": -2.0, "yaw_deg": 30.0}, "captured_at": "2026-12-17T09:30:00Z",
 "mode": "auto", "observation_id": "rover-1-000042", "params": {"recipe": "paper"},
 "k": 3, "filter": {"robot_id": "rover-2", "region": [0, 0, 10, 10]}, "exact": true}"#;

/// An export document as the service writes it (every required field).
fn export_document() -> String {
    serde_json::json!({
        "format": landmark_registry::wire::json::EXPORT_FORMAT, "exported_at": "2026-12-17T00:00:00Z",
        "landmarks": [{"landmark_id": "a", "label": "x", "created_at": "2026-12-17T00:00:00Z",
                       "updated_at": "2026-12-17T00:00:00Z", "aspects": []}]
    })
    .to_string()
}

fn spatiogram() -> landmark_registry::spatiogram::Spatiogram {
    synth::random::single_gaussian(7, 8)
}

fn index_record() -> Vec<u8> {
    let s = spatiogram();
    let screen = Screen::new(&s, &Prepared::new(&s), &ScreenParams::default());
    encode_index_record(&stand_in(&s), &screen)
}

/// `meta` parsed, written and parsed again gives the same JSON.
fn meta_round_trips(meta: &FrameMeta) -> bool {
    let json = serde_json::to_value(meta).unwrap();
    let again: FrameMeta = serde_json::from_value(json.clone()).unwrap();
    serde_json::to_value(&again).unwrap() == json
}

#[test]
fn unmutated_inputs_decode_and_round_trip() {
    let meta = parse_json::<FrameMeta>("meta", META.as_bytes()).unwrap();
    assert_eq!(meta.provenance.sensor_id, "rover-1-stereo");
    assert_eq!(meta.provenance.pose.unwrap().yaw_deg, Some(30.0));
    assert_eq!((meta.query.k, meta.query.exact), (Some(3), Some(true)));
    assert!(meta_round_trips(&meta));
    let doc = parse_json::<ExportDocument>("document", export_document().as_bytes()).unwrap();
    assert_eq!(doc.landmarks[0].created_at, "2026-12-17T00:00:00Z");
    let again: ExportDocument =
        serde_json::from_str(&serde_json::to_string(&doc).unwrap()).unwrap();
    assert_eq!(again, doc);
    let s = spatiogram();
    assert_eq!(
        decode_spatiogram_blob(&encode_spatiogram_blob(&s)).unwrap(),
        s
    );
    let (decoded, screen) = decode_index_record(&index_record()).unwrap();
    assert_eq!(decoded, stand_in(&s));
    assert_eq!(
        screen,
        Screen::new(&s, &Prepared::new(&s), &ScreenParams::default())
    );
}

#[test]
fn errors_inside_flattened_fields_name_the_field() {
    for (meta, field) in [
        (
            r#"{"window": {"x": 0, "y": 0, "w": 1, "h": 1}, "pose": {"x": "far"}}"#,
            "meta.pose.x",
        ),
        (
            r#"{"window": {"x": 0, "y": 0, "w": 1, "h": 1}, "k": -1}"#,
            "meta.k",
        ),
        (
            r#"{"window": {"x": 0, "y": 0, "w": 1, "h": 1}, "filter": {"robot": "a"}}"#,
            "meta.filter.robot",
        ),
        (
            r#"{"window": {"x": 0, "y": 0, "w": 1, "h": 1}, "robot": "a"}"#,
            "meta.robot",
        ),
        (
            r#"{"window": {"x": 0, "y": "top", "w": 1, "h": 1}}"#,
            "meta.window.y",
        ),
    ] {
        let err = parse_json::<FrameMeta>("meta", meta.as_bytes()).unwrap_err();
        assert_eq!(err.field, field, "{meta}: {err}");
        assert!(!err.message.contains('\u{1f}'), "{err}");
    }
}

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
        let original = spatiogram();
        let encoded = encode_spatiogram_blob(&original);
        let blob = mutate(&encoded, &e, s, c);
        match decode_spatiogram_blob(&blob) {
            // what decodes is a valid spatiogram: written again, it reads back the same
            Ok(decoded) => {
                prop_assert_eq!(&decode_spatiogram_blob(&encode_spatiogram_blob(&decoded)).unwrap(), &decoded);
                if blob == encoded {
                    prop_assert_eq!(&decoded, &original);
                }
            }
            Err(err) => prop_assert!(blob != encoded, "the unmutated blob is refused: {}", err),
        }
        let encoded = index_record();
        let record = mutate(&encoded, &e, s, c);
        match decode_index_record(&record) {
            // a record that decodes is usable (its stand-in can be prepared) and
            // round-trips
            Some((stand_in, screen)) => {
                let _ = Prepared::new(&stand_in);
                let again = decode_index_record(&encode_index_record(&stand_in, &screen));
                prop_assert_eq!(again, Some((stand_in, screen)));
            }
            None => prop_assert!(record != encoded, "the unmutated record is refused"),
        }
    }

    #[test]
    fn frame_meta_and_export_documents_parse_or_refuse_naming_the_field(e in edits(), s in splice(), c in cut()) {
        let meta = mutate(META.as_bytes(), &e, s, c);
        match parse_json::<FrameMeta>("meta", &meta) {
            Ok(parsed) => prop_assert!(meta_round_trips(&parsed)),
            Err(err) => {
                prop_assert!(meta != META.as_bytes(), "the unmutated meta is refused: {}", err);
                prop_assert!(err.to_string().starts_with("meta"), "{}", err);
            }
        }
        let base = export_document();
        let doc = mutate(base.as_bytes(), &e, s, c);
        match parse_json::<ExportDocument>("document", &doc) {
            Ok(parsed) => {
                let again: ExportDocument = serde_json::from_str(&serde_json::to_string(&parsed).unwrap()).unwrap();
                prop_assert_eq!(again, parsed);
            }
            Err(err) => {
                prop_assert!(doc != base.as_bytes(), "the unmutated document is refused: {}", err);
                prop_assert!(err.to_string().starts_with("document"), "{}", err);
            }
        }
    }
}
