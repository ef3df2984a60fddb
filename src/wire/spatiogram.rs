//! Spatiogram ⇄ `landmark.v1.Spatiogram`, and the storage blob.

use prost::Message;

use super::pb;
use super::reader::Reader;
use crate::spatiogram::{
    Bin, Channel, Component, Gaussian, Mixture, Scheme, Spatiogram, SpatiogramError,
};

/// Version byte in front of every stored descriptor; bump it when the encoding
/// changes so old rows can still be read (or migrated) deliberately. Format 1 is
/// the protobuf message (still read); format 2, written since, holds the same
/// numbers as flat little-endian arrays, because a query decodes every full
/// descriptor it searches and format 1 took 0.1–0.5 ms each (BENCHMARKS.md,
/// "Fleet scale").
pub const BLOB_FORMAT: u8 = 2;
const PROTOBUF_BLOB: u8 = 1;

pub fn spatiogram_to_pb(h: &Spatiogram) -> pb::Spatiogram {
    pb::Spatiogram {
        scheme: h.scheme().name().to_string(),
        points: h.points(),
        channels: h
            .channels()
            .iter()
            .zip(h.scheme().channels())
            .map(|(c, spec)| pb::Channel {
                name: spec.name.to_string(),
                bins: c
                    .bins()
                    .iter()
                    .map(|b| pb::Bin {
                        index: u32::from(b.index()),
                        n: b.n(),
                        components: b
                            .mixture()
                            .components()
                            .iter()
                            .map(|comp| pb::Component {
                                weight: comp.weight,
                                mean: comp.gaussian.mean_array().to_vec(),
                                cov: comp.gaussian.cov_upper().to_vec(),
                            })
                            .collect(),
                    })
                    .collect(),
            })
            .collect(),
    }
}

/// The field's name is built only for an error: stored descriptors are decoded on
/// every query that loads them.
fn array<const N: usize>(
    field: impl FnOnce() -> String,
    values: &[f64],
) -> Result<[f64; N], SpatiogramError> {
    values.try_into().map_err(|_| {
        SpatiogramError::invalid(
            field(),
            format!("needs exactly {N} numbers, got {}", values.len()),
        )
    })
}

/// Validate and convert; errors name the field under `prefix` (e.g. `spatiogram`).
pub fn spatiogram_from_pb(
    prefix: &str,
    msg: &pb::Spatiogram,
) -> Result<Spatiogram, SpatiogramError> {
    let at = |rest: &str| {
        if prefix.is_empty() {
            rest.to_string()
        } else {
            format!("{prefix}.{rest}")
        }
    };
    let scheme = Scheme::parse(&msg.scheme).map_err(|e| e.within(prefix))?;
    let specs = scheme.channels();
    let mut channels: Vec<Option<Channel>> = vec![None; specs.len()];
    for (ci, ch) in msg.channels.iter().enumerate() {
        let slot = specs
            .iter()
            .position(|s| s.name == ch.name)
            .ok_or_else(|| {
                let names: Vec<&str> = specs.iter().map(|s| s.name).collect();
                SpatiogramError::invalid(
                    at(&format!("channels[{ci}].name")),
                    format!(
                        "{:?} is not a channel of {} (expected one of {names:?})",
                        ch.name,
                        scheme.name()
                    ),
                )
            })?;
        if channels[slot].is_some() {
            return Err(SpatiogramError::invalid(
                at(&format!("channels[{ci}].name")),
                format!("channel {:?} appears twice", ch.name),
            ));
        }
        let mut bins = Vec::with_capacity(ch.bins.len());
        for (bi, b) in ch.bins.iter().enumerate() {
            let bin_path = || at(&format!("channels[{ci}].bins[{bi}]"));
            let here = |rest: &str| format!("{}.{rest}", bin_path());
            let index = u16::try_from(b.index).map_err(|_| {
                SpatiogramError::invalid(here("index"), format!("{} is out of range", b.index))
            })?;
            let mut comps = Vec::with_capacity(b.components.len());
            for (k, c) in b.components.iter().enumerate() {
                let field = |rest: &str| here(&format!("components[{k}].{rest}"));
                let gaussian = Gaussian::new(
                    array(|| field("mean"), &c.mean)?,
                    array(|| field("cov"), &c.cov)?,
                )
                .map_err(|e| e.within(&here(&format!("components[{k}]"))))?;
                comps.push(Component {
                    weight: c.weight,
                    gaussian,
                });
            }
            let mixture = Mixture::new(comps).map_err(|e| e.within(&bin_path()))?;
            bins.push(Bin::new(index, b.n, mixture).map_err(|e| e.within(&bin_path()))?);
        }
        channels[slot] =
            Some(Channel::new(bins).map_err(|e| e.within(&at(&format!("channels[{ci}]"))))?);
    }
    let channels = channels
        .into_iter()
        .map(Option::unwrap_or_default)
        .collect();
    Spatiogram::new(scheme, msg.points, channels).map_err(|e| e.within(prefix))
}

/// `[BLOB_FORMAT]`, then the scheme's name (u16 length), the point count (u64)
/// and per channel of the scheme, in its order: the bin count (u32), and per bin
/// its index (u16), fraction (f64) and component count (u32), then per component
/// its weight, mean (3) and covariance's upper triangle (6) as f64.
pub fn encode_spatiogram_blob(h: &Spatiogram) -> Vec<u8> {
    let components: usize = h
        .channels()
        .iter()
        .flat_map(|c| c.bins())
        .map(|b| b.mixture().components().len())
        .sum();
    let name = h.scheme().name();
    let mut out = Vec::with_capacity(16 + name.len() + components * 80);
    out.push(BLOB_FORMAT);
    out.extend_from_slice(&(name.len() as u16).to_le_bytes());
    out.extend_from_slice(name.as_bytes());
    out.extend_from_slice(&h.points().to_le_bytes());
    for channel in h.channels() {
        out.extend_from_slice(&(channel.bins().len() as u32).to_le_bytes());
        for bin in channel.bins() {
            out.extend_from_slice(&bin.index().to_le_bytes());
            out.extend_from_slice(&bin.n().to_le_bytes());
            let comps = bin.mixture().components();
            out.extend_from_slice(&(comps.len() as u32).to_le_bytes());
            for c in comps {
                out.extend_from_slice(&c.weight.to_le_bytes());
                for v in c
                    .gaussian
                    .mean_array()
                    .iter()
                    .chain(&c.gaussian.cov_upper())
                {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
    }
    out
}

/// The format-1 blob (`[1] ++ protobuf`): what request fingerprints are made of.
pub fn protobuf_blob(h: &Spatiogram) -> Vec<u8> {
    let msg = spatiogram_to_pb(h);
    let mut out = Vec::with_capacity(1 + msg.encoded_len());
    out.push(PROTOBUF_BLOB);
    msg.encode(&mut out).expect("a Vec grows as needed");
    out
}

/// Bytes of one bin header and one component in format 2.
const FLAT_BIN: usize = 2 + 8 + 4;
const FLAT_COMPONENT: usize = 8 * 10;

/// Decode a stored descriptor, re-validating it (a corrupt row is an error, not a panic).
pub fn decode_spatiogram_blob(bytes: &[u8]) -> Result<Spatiogram, SpatiogramError> {
    match bytes.split_first() {
        Some((&BLOB_FORMAT, body)) => decode_flat(body),
        Some((&PROTOBUF_BLOB, body)) => {
            let msg = pb::Spatiogram::decode(body).map_err(|e| {
                SpatiogramError::invalid("descriptor", format!("corrupt protobuf: {e}"))
            })?;
            spatiogram_from_pb("descriptor", &msg)
        }
        Some((v, _)) => Err(SpatiogramError::invalid(
            "descriptor",
            format!("unknown blob format {v}"),
        )),
        None => Err(SpatiogramError::invalid("descriptor", "empty blob")),
    }
}

fn decode_flat(body: &[u8]) -> Result<Spatiogram, SpatiogramError> {
    let damaged = || SpatiogramError::invalid("descriptor", "truncated or damaged blob");
    let mut r = Reader::new(body);
    let name_len = usize::from(r.u16().ok_or_else(damaged)?);
    let name = std::str::from_utf8(r.take(name_len).ok_or_else(damaged)?).map_err(|_| damaged())?;
    let scheme = Scheme::parse(name).map_err(|e| e.within("descriptor"))?;
    let points = r.u64().ok_or_else(damaged)?;
    let mut channels = Vec::with_capacity(scheme.channels().len());
    for c in 0..scheme.channels().len() {
        let n_bins = r.count(FLAT_BIN).ok_or_else(damaged)?;
        let mut bins = Vec::with_capacity(n_bins);
        for b in 0..n_bins {
            let at = || format!("descriptor.channels[{c}].bins[{b}]");
            let (index, n) = (r.u16().ok_or_else(damaged)?, r.f64().ok_or_else(damaged)?);
            let n_comps = r.count(FLAT_COMPONENT).ok_or_else(damaged)?;
            let mut comps = Vec::with_capacity(n_comps);
            for _ in 0..n_comps {
                let [weight, m0, m1, m2, c0, c1, c2, c3, c4, c5] =
                    r.f64s::<10>().ok_or_else(damaged)?;
                let gaussian = Gaussian::new([m0, m1, m2], [c0, c1, c2, c3, c4, c5])
                    .map_err(|e| e.within(&at()))?;
                comps.push(Component { weight, gaussian });
            }
            let mixture = Mixture::new(comps).map_err(|e| e.within(&at()))?;
            bins.push(Bin::new(index, n, mixture).map_err(|e| e.within(&at()))?);
        }
        channels
            .push(Channel::new(bins).map_err(|e| e.within(&format!("descriptor.channels[{c}]")))?);
    }
    if !r.is_empty() {
        return Err(damaged());
    }
    Spatiogram::new(scheme, points, channels).map_err(|e| e.within("descriptor"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use synth::cloud::{CloudObject, ViewSampling, DEBRIS_PALETTE};

    fn sample() -> Spatiogram {
        CloudObject::random(3, &DEBRIS_PALETTE)
            .view(0.4, &ViewSampling::default())
            .spatiogram(&Default::default())
            .unwrap()
    }

    #[test]
    fn blob_round_trips_exactly() {
        let h = sample();
        let blob = encode_spatiogram_blob(&h);
        assert_eq!(blob[0], BLOB_FORMAT);
        assert_eq!(decode_spatiogram_blob(&blob).unwrap(), h);
        assert!(decode_spatiogram_blob(&[]).is_err());
        assert!(decode_spatiogram_blob(&[9, 1, 2]).is_err());
        assert!(decode_spatiogram_blob(&[BLOB_FORMAT, 0xff, 0xff]).is_err());
        for cut in [1, 3, 20, blob.len() / 2, blob.len() - 1] {
            assert!(
                decode_spatiogram_blob(&blob[..cut]).is_err(),
                "cut at {cut}"
            );
        }
        let mut longer = blob.clone();
        longer.push(0);
        assert!(decode_spatiogram_blob(&longer).is_err());
        // a damaged number is refused by the same validation as any input
        let mut nan = blob.clone();
        let last = nan.len() - 8;
        nan[last..].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(decode_spatiogram_blob(&nan).is_err());
    }

    #[test]
    fn rows_of_the_protobuf_format_still_decode() {
        let h = sample();
        assert_eq!(decode_spatiogram_blob(&protobuf_blob(&h)).unwrap(), h);
    }

    #[test]
    fn invalid_messages_name_the_field() {
        let mut msg = spatiogram_to_pb(&sample());
        msg.channels[1].bins[0].components[0].cov = vec![1.0, 2.0, 0.0, 1.0, 0.0, 1.0];
        let e = spatiogram_from_pb("spatiogram", &msg).unwrap_err();
        assert_eq!(
            e.field(),
            Some("spatiogram.channels[1].bins[0].components[0].cov"),
            "{e}"
        );
        let mut msg = spatiogram_to_pb(&sample());
        msg.channels[0].bins[0].components[0].mean = vec![0.0, 1.0];
        let e = spatiogram_from_pb("spatiogram", &msg).unwrap_err();
        assert_eq!(
            e.field(),
            Some("spatiogram.channels[0].bins[0].components[0].mean")
        );
        let mut msg = spatiogram_to_pb(&sample());
        msg.channels[2].name = "B".into();
        let e = spatiogram_from_pb("spatiogram", &msg).unwrap_err();
        assert_eq!(e.field(), Some("spatiogram.channels[2].name"));
        let mut msg = spatiogram_to_pb(&sample());
        msg.scheme = "rgb32".into();
        assert_eq!(
            spatiogram_from_pb("spatiogram", &msg).unwrap_err().field(),
            Some("spatiogram.scheme")
        );
        let mut msg = spatiogram_to_pb(&sample());
        msg.channels[0].bins[0].n = f64::NAN;
        let e = spatiogram_from_pb("spatiogram", &msg).unwrap_err();
        assert_eq!(e.field(), Some("spatiogram.channels[0].bins[0].n"), "{e}");
    }
}
