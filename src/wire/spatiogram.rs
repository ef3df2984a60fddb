//! Spatiogram ⇄ `landmark.v1.Spatiogram`, and the storage blob.

use prost::Message;

use super::pb;
use crate::spatiogram::{
    Bin, Channel, Component, Gaussian, Mixture, Scheme, Spatiogram, SpatiogramError,
};

/// Version byte in front of every stored descriptor; bump it when the encoding
/// changes so old rows can still be read (or migrated) deliberately.
pub const BLOB_FORMAT: u8 = 1;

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

fn array<const N: usize>(field: String, values: &[f64]) -> Result<[f64; N], SpatiogramError> {
    values.try_into().map_err(|_| {
        SpatiogramError::invalid(
            field,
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
            let bin_path = at(&format!("channels[{ci}].bins[{bi}]"));
            let here = |rest: &str| format!("{bin_path}.{rest}");
            let index = u16::try_from(b.index).map_err(|_| {
                SpatiogramError::invalid(here("index"), format!("{} is out of range", b.index))
            })?;
            let mut comps = Vec::with_capacity(b.components.len());
            for (k, c) in b.components.iter().enumerate() {
                let field = |rest: &str| here(&format!("components[{k}].{rest}"));
                let gaussian =
                    Gaussian::new(array(field("mean"), &c.mean)?, array(field("cov"), &c.cov)?)
                        .map_err(|e| e.within(&here(&format!("components[{k}]"))))?;
                comps.push(Component {
                    weight: c.weight,
                    gaussian,
                });
            }
            let mixture = Mixture::new(comps).map_err(|e| e.within(&bin_path))?;
            bins.push(Bin::new(index, b.n, mixture).map_err(|e| e.within(&bin_path))?);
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

/// `[BLOB_FORMAT] ++ protobuf`.
pub fn encode_spatiogram_blob(h: &Spatiogram) -> Vec<u8> {
    let msg = spatiogram_to_pb(h);
    let mut out = Vec::with_capacity(1 + msg.encoded_len());
    out.push(BLOB_FORMAT);
    msg.encode(&mut out).expect("a Vec grows as needed");
    out
}

/// Decode a stored descriptor, re-validating it (a corrupt row is an error, not a panic).
pub fn decode_spatiogram_blob(bytes: &[u8]) -> Result<Spatiogram, SpatiogramError> {
    match bytes.split_first() {
        Some((&BLOB_FORMAT, body)) => {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::cloud::{CloudObject, ViewSampling, DEBRIS_PALETTE};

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
