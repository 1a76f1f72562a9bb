//! The policy byte format: one self-describing, checksummed, compressed encoding for every domain's
//! policy, used by the policy cache and on the wire (design.md §7, §10). The format is specified in
//! `docs/policy-format.md`; this file implements it.
//!
//! ```text
//! offset size field
//!      0    4 magic "CRSP"
//!      4    2 format version, u16 LE (1)
//!      6    1 kind: 1 tile weights, 2 Q-table, 3 opaque
//!      7    1 reserved, 0
//!      8    8 uncompressed payload length, u64 LE
//!     16    4 CRC-32 (IEEE) of bytes 0..16 followed by the uncompressed payload, u32 LE
//!     20    … the payload as one zlib stream (RFC 1950), nothing after it
//! ```
//!
//! This file is the envelope; each policy kind writes and reads its own payload next to its table
//! (`TileWeights::to_payload`, `QTable::to_payload`, their shared layout in
//! [`table_payload`](super::table_payload)). Payloads are little-endian and sorted by key, so equal
//! policies encode to equal bytes:
//! - tile weights: `u32` entry count, `u32` action count (5), then per entry a `u64` tile key and
//!   5 `f32` weights;
//! - Q-table: `u32` entry count, `u32` action count (5), then per entry a `u128` observation and
//!   5 `f32` values;
//! - opaque: the bytes themselves (a domain with its own table puts its payload here).
//!
//! Decoding checks everything before trusting it and never allocates more than the bytes can
//! produce: the declared length is capped ([`MAX_PAYLOAD_LENGTH`], and what deflate can expand the
//! body to), decompression stops one byte past the declared length, and every error is typed.

use crate::domain::blockdude::TileWeights;
use crate::domain::keycorridor::QTable;
use flate2::bufread::ZlibDecoder;
use flate2::Compression;
use std::io::Read;

/// The first four bytes of every encoded policy.
pub const POLICY_MAGIC: [u8; 4] = *b"CRSP";
/// The format version this build writes and reads.
pub const POLICY_FORMAT_VERSION: u16 = 1;
/// Bytes before the compressed payload.
pub const HEADER_LENGTH: usize = 20;
/// Bytes covered by the checksum before the payload (the header without the checksum field).
const CHECKSUMMED_HEADER_LENGTH: usize = 16;
/// The largest payload a decoder accepts (256 MiB).
pub const MAX_PAYLOAD_LENGTH: u64 = 1 << 28;
/// Deflate expands at most ~1032:1; a declared length beyond this times the body is impossible.
const MAX_DEFLATE_EXPANSION: u64 = 1032;

/// The kind byte of each policy variant.
const KIND_TILE_WEIGHTS: u8 = 1;
const KIND_Q_TABLE: u8 = 2;
const KIND_OPAQUE: u8 = 3;

/// Format tags naming the formats on the wire (`policy_format` next to the bytes).
pub const TILE_WEIGHTS_FORMAT_TAG: &str = "cursus.tile-weights.v1";
/// See [`TILE_WEIGHTS_FORMAT_TAG`].
pub const Q_TABLE_FORMAT_TAG: &str = "cursus.q-table.v1";
/// See [`TILE_WEIGHTS_FORMAT_TAG`].
pub const OPAQUE_FORMAT_TAG: &str = "cursus.opaque.v1";

/// A policy of any domain.
#[derive(Clone, Debug, PartialEq)]
pub enum Policy {
    /// Block Dude: SARSA(λ) tile weights.
    TileWeights(TileWeights),
    /// KeyCorridor: the Q-learning table.
    QTable(QTable),
    /// The synthetic domain: bytes passed through untouched.
    Opaque(Vec<u8>),
}

/// Why bytes are not a valid encoded policy.
#[derive(thiserror::Error, Debug, Clone, PartialEq, Eq)]
pub enum PolicyCodecError {
    /// Fewer bytes than the header.
    #[error("policy bytes truncated: {length} bytes, the header alone takes {HEADER_LENGTH}")]
    Truncated { length: usize },
    /// The bytes do not start with [`POLICY_MAGIC`].
    #[error(
        "not an encoded policy: magic bytes {found:02x?}, expected {POLICY_MAGIC:02x?} (\"CRSP\")"
    )]
    BadMagic { found: [u8; 4] },
    /// A format version this build cannot read.
    #[error(
        "policy format version {found} is not supported (this build reads version {supported})"
    )]
    UnsupportedVersion { found: u16, supported: u16 },
    /// A kind byte outside 1..=3.
    #[error("unknown policy kind {0}")]
    UnknownKind(u8),
    /// The declared payload length is above the decoder's limit or above what the body can hold.
    #[error("declared payload length {declared} exceeds the limit {limit} for these bytes")]
    PayloadTooLarge { declared: u64, limit: u64 },
    /// The zlib stream is corrupt or cut short.
    #[error("policy payload does not decompress: {detail}")]
    Decompression { detail: String },
    /// The zlib stream ended before the declared length.
    #[error("policy payload is {found} bytes, the header declares {declared}")]
    PayloadShorterThanDeclared { declared: u64, found: u64 },
    /// The zlib stream holds more than the declared length.
    #[error("policy payload is longer than the declared {declared} bytes")]
    PayloadLongerThanDeclared { declared: u64 },
    /// Bytes follow the end of the zlib stream.
    #[error("{count} bytes follow the end of the compressed payload")]
    TrailingBytes { count: usize },
    /// The checksum does not match the header and payload.
    #[error("policy checksum mismatch: header says {expected:#010x}, content gives {found:#010x}")]
    ChecksumMismatch { expected: u32, found: u32 },
    /// The payload breaks a rule of its kind (see `docs/policy-format.md`).
    #[error("malformed policy payload: {what}")]
    Malformed { what: &'static str },
    /// The bytes decode, but to another format than the tag that came with them.
    #[error("policy bytes are {found}, but were labelled {declared:?}")]
    FormatTagMismatch {
        declared: String,
        found: &'static str,
    },
}

/// The wire name of a policy's format, e.g. `"cursus.tile-weights.v1"`.
pub fn policy_format_tag(policy: &Policy) -> &'static str {
    match policy {
        Policy::TileWeights(_) => TILE_WEIGHTS_FORMAT_TAG,
        Policy::QTable(_) => Q_TABLE_FORMAT_TAG,
        Policy::Opaque(_) => OPAQUE_FORMAT_TAG,
    }
}

/// Encodes a policy (deterministic: equal policies give equal bytes). Decoders refuse payloads
/// above [`MAX_PAYLOAD_LENGTH`] (256 MiB, about 7 M Q-table or 9 M tile entries).
pub fn encode_policy(policy: &Policy) -> Vec<u8> {
    let (kind, payload) = match policy {
        Policy::TileWeights(weights) => (KIND_TILE_WEIGHTS, weights.to_payload()),
        Policy::QTable(table) => (KIND_Q_TABLE, table.to_payload()),
        Policy::Opaque(bytes) => (KIND_OPAQUE, bytes.clone()),
    };
    let mut header = Vec::with_capacity(HEADER_LENGTH + payload.len() / 2);
    header.extend_from_slice(&POLICY_MAGIC);
    header.extend_from_slice(&POLICY_FORMAT_VERSION.to_le_bytes());
    header.push(kind);
    header.push(0);
    header.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    let checksum = checksum(&header, &payload);
    header.extend_from_slice(&checksum.to_le_bytes());
    compress_into(header, &payload)
}

thread_local! {
    /// One zlib compressor per thread, reset between policies: creating one allocates and clears
    /// several hundred KiB, which cost more than compressing a small policy.
    static COMPRESSOR: std::cell::RefCell<flate2::Compress> =
        std::cell::RefCell::new(flate2::Compress::new(Compression::default(), true));
}

/// Payloads shorter than this are stored, not compressed: resetting the compressor (clearing its
/// tables) costs more than a small payload could save.
const STORED_BELOW: usize = 512;

/// Appends the zlib stream of `payload` to `output`.
fn compress_into(mut output: Vec<u8>, payload: &[u8]) -> Vec<u8> {
    if payload.len() < STORED_BELOW {
        return store_into(output, payload);
    }
    COMPRESSOR.with(|compressor| {
        let mut compressor = compressor.borrow_mut();
        compressor.reset();
        let mut consumed = 0;
        loop {
            output.reserve(payload.len() / 2 + 64);
            let before = compressor.total_in();
            let status = compressor
                .compress_vec(
                    &payload[consumed..],
                    &mut output,
                    flate2::FlushCompress::Finish,
                )
                .expect("compressing into a Vec cannot fail");
            consumed += (compressor.total_in() - before) as usize;
            if status == flate2::Status::StreamEnd {
                return output;
            }
        }
    })
}

/// Appends `payload` (shorter than 64 KiB) as a zlib stream of one stored deflate block
/// (RFC 1950 header, RFC 1951 §3.2.4 block, Adler-32 trailer).
fn store_into(mut output: Vec<u8>, payload: &[u8]) -> Vec<u8> {
    let length = u16::try_from(payload.len()).expect("a stored payload is below 64 KiB");
    output.extend_from_slice(&[0x78, 0x01]); // deflate, 32 KiB window, fastest; check bits
    output.push(0x01); // final block, stored
    output.extend_from_slice(&length.to_le_bytes());
    output.extend_from_slice(&(!length).to_le_bytes());
    output.extend_from_slice(payload);
    output.extend_from_slice(&adler32(payload).to_be_bytes());
    output
}

/// zlib's Adler-32 checksum.
fn adler32(bytes: &[u8]) -> u32 {
    const MODULUS: u32 = 65521;
    let (mut a, mut b) = (1u32, 0u32);
    for &byte in bytes {
        a = (a + u32::from(byte)) % MODULUS;
        b = (b + a) % MODULUS;
    }
    (b << 16) | a
}

/// Decodes bytes written by [`encode_policy`] (or by any implementation of the format).
pub fn decode_policy(bytes: &[u8]) -> Result<Policy, PolicyCodecError> {
    let header = parse_header(bytes)?;
    let body = &bytes[HEADER_LENGTH..];
    let payload = decompress(body, header.payload_length)?;
    let found = checksum(&bytes[..CHECKSUMMED_HEADER_LENGTH], &payload);
    if found != header.checksum {
        return Err(PolicyCodecError::ChecksumMismatch {
            expected: header.checksum,
            found,
        });
    }
    match header.kind {
        KIND_TILE_WEIGHTS => TileWeights::from_payload(&payload).map(Policy::TileWeights),
        KIND_Q_TABLE => QTable::from_payload(&payload).map(Policy::QTable),
        _ => Ok(Policy::Opaque(payload)),
    }
}

/// Decodes bytes that came labelled with a format tag, and checks the label.
pub fn decode_tagged_policy(format_tag: &str, bytes: &[u8]) -> Result<Policy, PolicyCodecError> {
    let policy = decode_policy(bytes)?;
    let found = policy_format_tag(&policy);
    if found != format_tag {
        return Err(PolicyCodecError::FormatTagMismatch {
            declared: format_tag.to_owned(),
            found,
        });
    }
    Ok(policy)
}

/// The fixed header fields, validated.
struct Header {
    kind: u8,
    payload_length: u64,
    checksum: u32,
}

fn parse_header(bytes: &[u8]) -> Result<Header, PolicyCodecError> {
    let Some(header) = bytes.first_chunk::<HEADER_LENGTH>() else {
        return Err(PolicyCodecError::Truncated {
            length: bytes.len(),
        });
    };
    let magic = [header[0], header[1], header[2], header[3]];
    if magic != POLICY_MAGIC {
        return Err(PolicyCodecError::BadMagic { found: magic });
    }
    let version = u16::from_le_bytes([header[4], header[5]]);
    if version != POLICY_FORMAT_VERSION {
        return Err(PolicyCodecError::UnsupportedVersion {
            found: version,
            supported: POLICY_FORMAT_VERSION,
        });
    }
    let kind = header[6];
    if !(KIND_TILE_WEIGHTS..=KIND_OPAQUE).contains(&kind) {
        return Err(PolicyCodecError::UnknownKind(kind));
    }
    if header[7] != 0 {
        return Err(PolicyCodecError::Malformed {
            what: "the reserved header byte is not 0",
        });
    }
    let payload_length = u64::from_le_bytes(header[8..16].try_into().expect("8 bytes"));
    let body_length = (bytes.len() - HEADER_LENGTH) as u64;
    let limit = MAX_PAYLOAD_LENGTH.min(body_length.saturating_mul(MAX_DEFLATE_EXPANSION));
    if payload_length > limit {
        return Err(PolicyCodecError::PayloadTooLarge {
            declared: payload_length,
            limit,
        });
    }
    Ok(Header {
        kind,
        payload_length,
        checksum: u32::from_le_bytes(header[16..20].try_into().expect("4 bytes")),
    })
}

/// Inflates the zlib body, reading at most one byte past the declared length.
fn decompress(body: &[u8], declared: u64) -> Result<Vec<u8>, PolicyCodecError> {
    let mut decoder = ZlibDecoder::new(body);
    let mut payload = Vec::with_capacity(declared.min(1 << 20) as usize);
    (&mut decoder)
        .take(declared + 1)
        .read_to_end(&mut payload)
        .map_err(|error| PolicyCodecError::Decompression {
            detail: error.to_string(),
        })?;
    let found = payload.len() as u64;
    if found > declared {
        return Err(PolicyCodecError::PayloadLongerThanDeclared { declared });
    }
    if found < declared {
        return Err(PolicyCodecError::PayloadShorterThanDeclared { declared, found });
    }
    let trailing = decoder.into_inner().len();
    if trailing != 0 {
        return Err(PolicyCodecError::TrailingBytes { count: trailing });
    }
    Ok(payload)
}

/// CRC-32 (IEEE, as zlib's `crc32`) of the header fields followed by the payload.
fn checksum(header_fields: &[u8], payload: &[u8]) -> u32 {
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(&header_fields[..CHECKSUMMED_HEADER_LENGTH]);
    hasher.update(payload);
    hasher.finalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::blockdude::tile_weights::TILE_ENTRY_LENGTH;
    use crate::domain::keycorridor::env::ACTION_COUNT;
    use flate2::write::ZlibEncoder;
    use proptest::prelude::*;
    use std::io::Write;

    /// Bytes of one entry of KeyCorridor's Q-table payload.
    const Q_ENTRY_LENGTH: usize = QTable::ENTRY_LENGTH;

    /// Bytes assembled by hand from the documented layout (independent of [`encode_policy`]),
    /// with a correct checksum over whatever header and payload are given.
    fn assemble(kind: u8, declared_length: u64, payload: &[u8]) -> Vec<u8> {
        let mut bytes = b"CRSP".to_vec();
        bytes.extend_from_slice(&1u16.to_le_bytes());
        bytes.extend_from_slice(&[kind, 0]);
        bytes.extend_from_slice(&declared_length.to_le_bytes());
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&bytes);
        hasher.update(payload);
        bytes.extend_from_slice(&hasher.finalize().to_le_bytes());
        let mut encoder = ZlibEncoder::new(bytes, Compression::fast());
        encoder.write_all(payload).unwrap();
        encoder.finish().unwrap()
    }

    fn sample_tile_weights() -> TileWeights {
        let mut weights = TileWeights::new();
        let coding = crate::domain::blockdude::TileCoding::new();
        for (i, key) in coding.active_tiles(&[0.3; 8]).into_iter().enumerate() {
            *weights.tile_values_mut(key) = [i as f32, -0.5, 1e-7, f32::MAX, -0.0];
        }
        weights.tile_values_mut(coding.active_tiles(&[0.9; 8])[2])[1] = 3.25;
        weights
    }

    fn sample_q_table() -> QTable {
        let mut table = QTable::new();
        table.action_values_mut(u128::MAX)[4] = -12.5;
        table.action_values_mut(0)[0] = 1.0;
        table.action_values_mut(0x0123_4567_89ab_cdef_0011_2233_4455_6677)[2] = 0.1;
        table
    }

    fn sample_policies() -> Vec<Policy> {
        vec![
            Policy::TileWeights(TileWeights::new()),
            Policy::TileWeights(sample_tile_weights()),
            Policy::QTable(QTable::new()),
            Policy::QTable(sample_q_table()),
            Policy::Opaque(Vec::new()),
            Policy::Opaque(b"synthetic policy bytes".to_vec()),
        ]
    }

    #[test]
    fn every_kind_round_trips() {
        for policy in sample_policies() {
            let bytes = encode_policy(&policy);
            assert_eq!(decode_policy(&bytes), Ok(policy.clone()));
            let tag = policy_format_tag(&policy);
            assert_eq!(decode_tagged_policy(tag, &bytes), Ok(policy));
        }
    }

    #[test]
    fn small_payloads_are_stored_and_large_ones_compressed_as_standard_zlib() {
        use std::io::Read;
        for length in [0, 1, 64, STORED_BELOW - 1, STORED_BELOW, 4096] {
            let payload: Vec<u8> = (0..length).map(|i| (i % 7) as u8).collect();
            let bytes = encode_policy(&Policy::Opaque(payload.clone()));
            let body = &bytes[HEADER_LENGTH..];
            let mut inflated = Vec::new();
            flate2::read::ZlibDecoder::new(body)
                .read_to_end(&mut inflated)
                .unwrap();
            assert_eq!(inflated, payload, "length {length}");
            let stored = body.len() == payload.len() + 2 + 5 + 4;
            assert_eq!(stored, length < STORED_BELOW, "length {length}");
            assert_eq!(
                decode_policy(&bytes),
                Ok(Policy::Opaque(payload)),
                "length {length}"
            );
        }
    }

    #[test]
    fn the_header_follows_the_documented_layout() {
        let weights = sample_tile_weights();
        let bytes = encode_policy(&Policy::TileWeights(weights.clone()));
        assert_eq!(&bytes[0..4], b"CRSP");
        assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), 1);
        assert_eq!(bytes[6], 1);
        assert_eq!(bytes[7], 0);
        let declared = u64::from_le_bytes(bytes[8..16].try_into().unwrap());
        assert_eq!(declared, 8 + 28 * weights.tile_count() as u64);

        let mut payload = Vec::new();
        ZlibDecoder::new(&bytes[20..])
            .read_to_end(&mut payload)
            .unwrap();
        assert_eq!(payload.len() as u64, declared);
        assert_eq!(u32::from_le_bytes(payload[0..4].try_into().unwrap()), 7);
        assert_eq!(u32::from_le_bytes(payload[4..8].try_into().unwrap()), 5);
        let first_key = u64::from_le_bytes(payload[8..16].try_into().unwrap());
        assert_eq!(first_key, weights.sorted_entries()[0].0);
        let mut crc_input = bytes[0..16].to_vec();
        crc_input.extend_from_slice(&payload);
        let stored_crc = u32::from_le_bytes(bytes[16..20].try_into().unwrap());
        assert_eq!(stored_crc, crc32fast::hash(&crc_input));
    }

    #[test]
    fn hand_assembled_bytes_decode() {
        // One Q-table entry, observation 2^100 + 3, values 1..=5, written straight from the spec.
        let observation: u128 = (1 << 100) + 3;
        let mut payload = 1u32.to_le_bytes().to_vec();
        payload.extend_from_slice(&5u32.to_le_bytes());
        payload.extend_from_slice(&observation.to_le_bytes());
        for value in [1.0f32, 2.0, 3.0, 4.0, 5.0] {
            payload.extend_from_slice(&value.to_le_bytes());
        }
        let bytes = assemble(2, payload.len() as u64, &payload);
        let Ok(Policy::QTable(table)) = decode_policy(&bytes) else {
            panic!("hand-assembled Q-table does not decode");
        };
        assert_eq!(table.state_count(), 1);
        assert_eq!(table.action_values(observation), [1.0, 2.0, 3.0, 4.0, 5.0]);
    }

    #[test]
    fn equal_policies_give_equal_bytes_whatever_the_insertion_order() {
        let mut forward = QTable::new();
        let mut backward = QTable::new();
        for observation in 0..100u128 {
            forward.action_values_mut(observation * 7)[1] = observation as f32;
        }
        for observation in (0..100u128).rev() {
            backward.action_values_mut(observation * 7)[1] = observation as f32;
        }
        assert_eq!(
            encode_policy(&Policy::QTable(forward)),
            encode_policy(&Policy::QTable(backward))
        );
    }

    #[test]
    fn header_errors_are_typed() {
        let valid = encode_policy(&Policy::QTable(sample_q_table()));
        assert_eq!(
            decode_policy(&valid[..19]),
            Err(PolicyCodecError::Truncated { length: 19 })
        );
        let mut bad_magic = valid.clone();
        bad_magic[0] = b'X';
        assert_eq!(
            decode_policy(&bad_magic),
            Err(PolicyCodecError::BadMagic { found: *b"XRSP" })
        );
        let mut future = valid.clone();
        future[4] = 2;
        assert_eq!(
            decode_policy(&future),
            Err(PolicyCodecError::UnsupportedVersion {
                found: 2,
                supported: 1
            })
        );
        let mut unknown = valid.clone();
        unknown[6] = 9;
        assert_eq!(
            decode_policy(&unknown),
            Err(PolicyCodecError::UnknownKind(9))
        );
        let mut reserved = valid.clone();
        reserved[7] = 1;
        assert!(matches!(
            decode_policy(&reserved),
            Err(PolicyCodecError::Malformed { .. })
        ));
        let mut relabelled = valid.clone();
        relabelled[6] = 3;
        assert!(matches!(
            decode_policy(&relabelled),
            Err(PolicyCodecError::ChecksumMismatch { .. })
        ));
        let mut bad_crc = valid;
        bad_crc[16] ^= 0xFF;
        assert!(matches!(
            decode_policy(&bad_crc),
            Err(PolicyCodecError::ChecksumMismatch { .. })
        ));
    }

    #[test]
    fn hostile_lengths_are_refused_without_allocating() {
        let huge = assemble(3, u64::MAX, b"tiny");
        assert!(matches!(
            decode_policy(&huge),
            Err(PolicyCodecError::PayloadTooLarge {
                declared: u64::MAX,
                ..
            })
        ));
        // Within the global cap but more than a 12-byte body could ever inflate to.
        let impossible = assemble(3, 1 << 24, b"");
        assert!(matches!(
            decode_policy(&impossible),
            Err(PolicyCodecError::PayloadTooLarge { .. })
        ));
        // A compression bomb (64 MiB of zeros) that declares 100 bytes: stopped after 101.
        let zeros = vec![0u8; 64 << 20];
        let bomb = assemble(3, 100, &zeros);
        assert!(
            bomb.len() * 100 < zeros.len(),
            "a real bomb: {} bytes",
            bomb.len()
        );
        assert_eq!(
            decode_policy(&bomb),
            Err(PolicyCodecError::PayloadLongerThanDeclared { declared: 100 })
        );
        let short = assemble(3, 10, b"abc");
        assert_eq!(
            decode_policy(&short),
            Err(PolicyCodecError::PayloadShorterThanDeclared {
                declared: 10,
                found: 3
            })
        );
    }

    #[test]
    fn trailing_bytes_and_corrupt_streams_are_refused() {
        let mut trailing = encode_policy(&Policy::Opaque(b"abc".to_vec()));
        trailing.extend_from_slice(b"zz");
        assert_eq!(
            decode_policy(&trailing),
            Err(PolicyCodecError::TrailingBytes { count: 2 })
        );
        let mut not_zlib = assemble(3, 3, b"abc");
        not_zlib.truncate(20);
        not_zlib.extend_from_slice(&[0xFF; 12]);
        assert!(matches!(
            decode_policy(&not_zlib),
            Err(PolicyCodecError::Decompression { .. })
        ));
    }

    #[test]
    fn payload_rules_are_enforced() {
        let entry = |key: u64| {
            let mut bytes = key.to_le_bytes().to_vec();
            bytes.extend_from_slice(&[0; 20]);
            bytes
        };
        let table = |count: u32, actions: u32, entries: &[Vec<u8>]| {
            let mut payload = count.to_le_bytes().to_vec();
            payload.extend_from_slice(&actions.to_le_bytes());
            for entry in entries {
                payload.extend_from_slice(entry);
            }
            assemble(1, payload.len() as u64, &payload)
        };
        let malformed = |bytes: &[u8]| {
            matches!(
                decode_policy(bytes),
                Err(PolicyCodecError::Malformed { .. })
            )
        };
        assert!(decode_policy(&table(2, 5, &[entry(1), entry(2)])).is_ok());
        assert!(malformed(&table(2, 5, &[entry(2), entry(1)])), "unsorted");
        assert!(malformed(&table(2, 5, &[entry(2), entry(2)])), "duplicate");
        assert!(
            malformed(&table(2, 4, &[entry(1), entry(2)])),
            "action count"
        );
        assert!(malformed(&table(3, 5, &[entry(1), entry(2)])), "count");
        assert!(malformed(&table(1, 5, &[entry(6 << 32)])), "tiling 6");
        assert!(malformed(&assemble(2, 4, &[1, 0, 0, 0])), "no prefix");
    }

    #[test]
    fn corruptions_never_yield_another_policy() {
        let mut large = sample_q_table();
        for key in 0..40u128 {
            large.action_values_mut(key * 7919)[(key % 5) as usize] = key as f32 * 0.25;
        }
        // A compressed body (level 6, header 78 9C) and a stored one (header 78 01).
        for (policy, level_byte) in [
            (Policy::QTable(large), 0x9C),
            (Policy::QTable(sample_q_table()), 0x01),
        ] {
            let bytes = encode_policy(&policy);
            // Bits that carry no content may flip harmlessly: the zlib header's FLEVEL hint
            // (78 9C and 78 01 are both valid headers for the same stream) and padding bits
            // (after the final compressed block, or in a stored block's header byte). Every other
            // flip is an error.
            assert_eq!(&bytes[20..22], &[0x78, level_byte]);
            let mut relevelled = bytes.clone();
            relevelled[21] = 0x9C ^ 0x01 ^ level_byte;
            assert_eq!(decode_policy(&relevelled), Ok(policy.clone()));
            let mut harmless = 0;
            for position in 0..bytes.len() {
                for flip in [0x01u8, 0x10, 0x80, 0xFF] {
                    let mut corrupt = bytes.clone();
                    corrupt[position] ^= flip;
                    match decode_policy(&corrupt) {
                        Err(_) => {}
                        Ok(decoded) => {
                            assert_eq!(decoded, policy, "byte {position} ^ {flip:#x}");
                            harmless += 1;
                        }
                    }
                    let header_or_checksums = position < 22 || position >= bytes.len() - 4;
                    if header_or_checksums && position != 21 {
                        assert!(
                            decode_policy(&corrupt).is_err(),
                            "byte {position} ^ {flip:#x}"
                        );
                    }
                }
            }
            // A larger compressed stream has more bits without content (code lengths of unused
            // symbols); the payload CRC makes sure none of them yields another policy.
            if level_byte == 0x01 {
                assert!(harmless <= 8, "{harmless} harmless flips");
            }
        }
    }

    #[test]
    fn every_truncation_of_a_valid_encoding_is_refused() {
        for policy in sample_policies() {
            let bytes = encode_policy(&policy);
            for length in 0..bytes.len() {
                assert!(decode_policy(&bytes[..length]).is_err(), "length {length}");
            }
        }
    }

    #[test]
    fn a_wrong_format_tag_is_refused() {
        let bytes = encode_policy(&Policy::QTable(sample_q_table()));
        assert_eq!(
            decode_tagged_policy(TILE_WEIGHTS_FORMAT_TAG, &bytes),
            Err(PolicyCodecError::FormatTagMismatch {
                declared: TILE_WEIGHTS_FORMAT_TAG.to_owned(),
                found: Q_TABLE_FORMAT_TAG
            })
        );
    }

    fn arbitrary_policy() -> impl Strategy<Value = Policy> {
        let values = proptest::array::uniform5(any::<f32>());
        let tile_key =
            (0u64..6, any::<u32>()).prop_map(|(tiling, low)| tiling << 32 | u64::from(low));
        let tiles = proptest::collection::vec((tile_key, values), 0..40).prop_map(|entries| {
            let mut weights = TileWeights::new();
            for (key, row) in entries {
                *weights.tile_values_mut(key) = row;
            }
            Policy::TileWeights(weights)
        });
        let rows = proptest::collection::vec((any::<u128>(), values), 0..40).prop_map(|entries| {
            let mut table = QTable::new();
            for (observation, row) in entries {
                *table.action_values_mut(observation) = row;
            }
            Policy::QTable(table)
        });
        let opaque = proptest::collection::vec(any::<u8>(), 0..300).prop_map(Policy::Opaque);
        prop_oneof![tiles, rows, opaque]
    }

    /// The payload inside valid encoded bytes.
    fn payload_of(bytes: &[u8]) -> Vec<u8> {
        let mut payload = Vec::new();
        ZlibDecoder::new(&bytes[HEADER_LENGTH..])
            .read_to_end(&mut payload)
            .unwrap();
        payload
    }

    /// What a decoder may return for any bytes: a typed error that says something, or a policy
    /// that is the exact content of the bytes (re-encoding it gives the same payload).
    fn assert_error_or_faithful(bytes: &[u8], decoded: Result<Policy, PolicyCodecError>) {
        match decoded {
            Err(error) => assert!(!error.to_string().is_empty()),
            Ok(policy) => {
                let again = encode_policy(&policy);
                assert_eq!(payload_of(&again), payload_of(bytes));
                assert_eq!(&again[..HEADER_LENGTH], &bytes[..HEADER_LENGTH]);
            }
        }
    }

    /// A payload of `kind` made of random entries: mostly well formed (sorted keys in range),
    /// sometimes not, so that both the accepting and the refusing paths run.
    fn arbitrary_payload() -> impl Strategy<Value = (u8, Vec<u8>)> {
        let entry_length = prop_oneof![Just(TILE_ENTRY_LENGTH), Just(Q_ENTRY_LENGTH)];
        (
            1u8..=3,
            entry_length,
            0usize..12,
            any::<bool>(),
            any::<u32>(),
            any::<u64>(),
        )
            .prop_flat_map(
                |(kind, entry_length, count, sorted, count_noise, key_offset)| {
                    proptest::collection::vec(any::<u8>(), count * entry_length).prop_map(
                        move |mut body| {
                            if sorted {
                                // Strictly increasing keys (tile keys within tiling 0).
                                for (index, entry) in
                                    body.chunks_exact_mut(entry_length).enumerate()
                                {
                                    let key = index as u64 * 977 + (key_offset & 0xff);
                                    entry[..8].copy_from_slice(&key.to_le_bytes());
                                    if entry_length == Q_ENTRY_LENGTH {
                                        entry[8..16].fill(0);
                                    }
                                }
                            }
                            let declared = if count_noise % 4 == 0 {
                                count_noise
                            } else {
                                count as u32
                            };
                            let mut payload = declared.to_le_bytes().to_vec();
                            payload.extend_from_slice(&(ACTION_COUNT as u32).to_le_bytes());
                            payload.extend_from_slice(&body);
                            (kind, payload)
                        },
                    )
                },
            )
    }

    proptest! {
        #![proptest_config(crate::tasks::fuzzing::fuzz_config(256))]

        #[test]
        fn random_policies_round_trip_bit_for_bit(policy in arbitrary_policy()) {
            let bytes = encode_policy(&policy);
            let decoded = decode_policy(&bytes).expect("a fresh encoding decodes");
            prop_assert_eq!(encode_policy(&decoded), bytes);
            prop_assert_eq!(decoded, policy);
        }

        #[test]
        fn random_bytes_give_a_typed_error_or_their_exact_policy(
            bytes in proptest::collection::vec(any::<u8>(), 0..400),
            tag in prop::sample::select(vec![TILE_WEIGHTS_FORMAT_TAG, Q_TABLE_FORMAT_TAG, OPAQUE_FORMAT_TAG, "", "cursus.other.v9"]),
        ) {
            assert_error_or_faithful(&bytes, decode_policy(&bytes));
            // The same bytes behind a valid-looking header get past the header checks.
            let mut framed = b"CRSP\x01\x00\x02\x00".to_vec();
            framed.extend_from_slice(&bytes);
            assert_error_or_faithful(&framed, decode_policy(&framed));
            if let Ok(policy) = decode_tagged_policy(tag, &framed) {
                prop_assert_eq!(policy_format_tag(&policy), tag);
            }
        }

        #[test]
        fn checksummed_random_payloads_give_a_typed_error_or_their_exact_policy(
            (kind, payload) in arbitrary_payload(),
            understate in any::<bool>(),
        ) {
            // A correct header and checksum around random content reach the payload rules.
            let declared = payload.len() as u64 - u64::from(understate && !payload.is_empty());
            let bytes = assemble(kind, declared, &payload);
            let decoded = decode_policy(&bytes);
            if understate && !payload.is_empty() {
                prop_assert!(decoded.is_err());
            } else {
                assert_error_or_faithful(&bytes, decoded);
            }
        }

        #[test]
        fn single_byte_corruptions_never_yield_another_policy(
            policy in arbitrary_policy(),
            position in any::<prop::sample::Index>(),
            flip in 1u8..=255,
        ) {
            let mut bytes = encode_policy(&policy);
            let position = position.index(bytes.len());
            bytes[position] ^= flip;
            // Either an error, or (only where the byte carries no content, e.g. the zlib
            // header's compression-level hint) exactly the original policy.
            if let Ok(decoded) = decode_policy(&bytes) {
                prop_assert_eq!(decoded, policy, "corruption at {} changed the policy", position);
            }
        }
    }
}
