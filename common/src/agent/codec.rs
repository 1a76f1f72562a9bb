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
//! This file is the envelope: a [`Policy`] is a [`PolicyKind`] and the payload's bytes, and the
//! codec never looks inside a payload. Each learner writes and reads its own kind's payload next
//! to its table (`TileWeights::to_payload`, `QTable::to_payload`, their shared layout in
//! [`table_payload`](super::table_payload)), and decodes it only when it trains on it or checks
//! it (`domain::policy_check`). Payloads are little-endian and sorted by key, so equal policies
//! encode to equal bytes:
//! - tile weights: `u32` entry count, `u32` action count (5), then per entry a `u64` tile key and
//!   5 `f32` weights;
//! - Q-table: `u32` entry count, `u32` action count (5), then per entry a `u128` observation and
//!   5 `f32` values;
//! - opaque: the bytes themselves (a domain with its own table puts its payload here).
//!
//! Decoding checks everything before trusting it and never allocates more than the bytes can
//! produce: the declared length is capped ([`MAX_PAYLOAD_LENGTH`], and what deflate can expand the
//! body to), decompression stops one byte past the declared length, and every error is typed.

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

/// Format tags naming the formats on the wire (`policy_format` next to the bytes).
pub const TILE_WEIGHTS_FORMAT_TAG: &str = "cursus.tile-weights.v1";
/// See [`TILE_WEIGHTS_FORMAT_TAG`].
pub const Q_TABLE_FORMAT_TAG: &str = "cursus.q-table.v1";
/// See [`TILE_WEIGHTS_FORMAT_TAG`].
pub const OPAQUE_FORMAT_TAG: &str = "cursus.opaque.v1";

/// What a policy's payload holds: the kind byte of the header (`docs/policy-format.md`, "Format
/// tags"). The codec knows the kinds by number and name only; the learner of each kind reads its
/// payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PolicyKind(u8);

impl PolicyKind {
    /// Kind 1: tile weights (Block Dude's SARSA(λ)).
    pub const TILE_WEIGHTS: PolicyKind = PolicyKind(1);
    /// Kind 2: a Q-table keyed by packed observations (KeyCorridor's Q-learning).
    pub const Q_TABLE: PolicyKind = PolicyKind(2);
    /// Kind 3: bytes the codec passes through untouched (the synthetic domain, the chain, a
    /// Python worker's policies).
    pub const OPAQUE: PolicyKind = PolicyKind(3);

    /// The kind of a header's kind byte.
    pub fn from_byte(byte: u8) -> Result<Self, PolicyCodecError> {
        match byte {
            1..=3 => Ok(PolicyKind(byte)),
            other => Err(PolicyCodecError::UnknownKind(other)),
        }
    }

    /// The header's kind byte.
    pub fn byte(self) -> u8 {
        self.0
    }

    /// The kind's name in messages: `tile-weights`, `q-table`, `opaque`.
    pub fn name(self) -> &'static str {
        match self.0 {
            1 => "tile-weights",
            2 => "q-table",
            _ => "opaque",
        }
    }

    /// The kind's format tag on the wire, e.g. `"cursus.tile-weights.v1"`.
    pub fn format_tag(self) -> &'static str {
        match self.0 {
            1 => TILE_WEIGHTS_FORMAT_TAG,
            2 => Q_TABLE_FORMAT_TAG,
            _ => OPAQUE_FORMAT_TAG,
        }
    }
}

/// A policy of any domain: its kind and its (uncompressed) payload.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Policy {
    kind: PolicyKind,
    payload: Vec<u8>,
}

impl Policy {
    /// A policy of `kind` whose payload is `payload` (the learner of the kind wrote it).
    pub fn new(kind: PolicyKind, payload: Vec<u8>) -> Self {
        Self { kind, payload }
    }

    /// An opaque policy: bytes passed through untouched.
    pub fn opaque(payload: Vec<u8>) -> Self {
        Self::new(PolicyKind::OPAQUE, payload)
    }

    /// What the payload holds.
    pub fn kind(&self) -> PolicyKind {
        self.kind
    }

    /// The payload, `None` if the policy is of another kind than `kind`.
    pub fn payload_of(&self, kind: PolicyKind) -> Option<&[u8]> {
        (self.kind == kind).then_some(&self.payload)
    }

    /// The payload if the policy is of `kind`, the kind `domain`'s learner reads; else what came
    /// instead.
    pub fn payload_for(&self, domain: &'static str, kind: PolicyKind) -> Result<&[u8], WrongKind> {
        self.payload_of(kind).ok_or(WrongKind {
            domain,
            expected: kind.name(),
            found: self.kind.name(),
        })
    }
}

/// A policy of another kind than a domain's learner reads ([`Policy::payload_for`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WrongKind {
    /// The domain.
    pub domain: &'static str,
    /// The kind its learner reads.
    pub expected: &'static str,
    /// The kind that came.
    pub found: &'static str,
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

/// Encodes a policy (deterministic: equal policies give equal bytes). Decoders refuse payloads
/// above [`MAX_PAYLOAD_LENGTH`] (256 MiB, about 7 M Q-table or 9 M tile entries).
pub fn encode_policy(policy: &Policy) -> Vec<u8> {
    let payload = &policy.payload;
    let mut header = Vec::with_capacity(HEADER_LENGTH + payload.len() / 2);
    header.extend_from_slice(&POLICY_MAGIC);
    header.extend_from_slice(&POLICY_FORMAT_VERSION.to_le_bytes());
    header.push(policy.kind.byte());
    header.push(0);
    header.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    let checksum = checksum(&header, payload);
    header.extend_from_slice(&checksum.to_le_bytes());
    compress_into(header, payload)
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

/// Decodes bytes written by [`encode_policy`] (or by any implementation of the format): checks the
/// envelope and returns the kind and payload; the payload's own rules are its learner's to check.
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
    Ok(Policy::new(header.kind, payload))
}

/// Decodes bytes that came labelled with a format tag, and checks the label.
pub fn decode_tagged_policy(format_tag: &str, bytes: &[u8]) -> Result<Policy, PolicyCodecError> {
    let policy = decode_policy(bytes)?;
    let found = policy.kind.format_tag();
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
    kind: PolicyKind,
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
    let kind = PolicyKind::from_byte(header[6])?;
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
pub(crate) mod tests {
    use super::*;
    use flate2::write::ZlibEncoder;
    use proptest::prelude::*;
    use std::io::Write;

    /// Bytes assembled by hand from the documented layout (independent of [`encode_policy`]),
    /// with a correct checksum over whatever header and payload are given.
    pub(crate) fn assemble(kind: u8, declared_length: u64, payload: &[u8]) -> Vec<u8> {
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

    /// The payload inside valid encoded bytes.
    pub(crate) fn payload_in(bytes: &[u8]) -> Vec<u8> {
        let mut payload = Vec::new();
        ZlibDecoder::new(&bytes[HEADER_LENGTH..])
            .read_to_end(&mut payload)
            .unwrap();
        payload
    }

    const KINDS: [PolicyKind; 3] = [
        PolicyKind::TILE_WEIGHTS,
        PolicyKind::Q_TABLE,
        PolicyKind::OPAQUE,
    ];

    /// A payload with some structure, so that zlib shrinks it.
    fn patterned(length: usize) -> Vec<u8> {
        (0..length).map(|i| ((i * 7) % 13) as u8).collect()
    }

    fn sample_policies() -> Vec<Policy> {
        let mut policies = Vec::new();
        for kind in KINDS {
            for length in [0, 8, 300, 2000] {
                policies.push(Policy::new(kind, patterned(length)));
            }
        }
        policies.push(Policy::opaque(b"synthetic policy bytes".to_vec()));
        policies
    }

    #[test]
    fn every_kind_round_trips() {
        for policy in sample_policies() {
            let bytes = encode_policy(&policy);
            assert_eq!(decode_policy(&bytes), Ok(policy.clone()));
            let tag = policy.kind().format_tag();
            assert_eq!(decode_tagged_policy(tag, &bytes), Ok(policy));
        }
    }

    #[test]
    fn kinds_are_the_documented_bytes_names_and_tags() {
        let documented = [
            (1, "tile-weights", TILE_WEIGHTS_FORMAT_TAG),
            (2, "q-table", Q_TABLE_FORMAT_TAG),
            (3, "opaque", OPAQUE_FORMAT_TAG),
        ];
        for (kind, (byte, name, tag)) in KINDS.into_iter().zip(documented) {
            assert_eq!(kind.byte(), byte);
            assert_eq!(kind.name(), name);
            assert_eq!(kind.format_tag(), tag);
            assert_eq!(PolicyKind::from_byte(byte), Ok(kind));
        }
        for byte in [0, 4, 255] {
            assert_eq!(
                PolicyKind::from_byte(byte),
                Err(PolicyCodecError::UnknownKind(byte))
            );
        }
        let policy = Policy::new(PolicyKind::Q_TABLE, vec![1, 2]);
        assert_eq!(policy.payload_of(PolicyKind::Q_TABLE), Some(&[1u8, 2][..]));
        assert_eq!(policy.payload_of(PolicyKind::TILE_WEIGHTS), None);
    }

    #[test]
    fn small_payloads_are_stored_and_large_ones_compressed_as_standard_zlib() {
        for length in [0, 1, 64, STORED_BELOW - 1, STORED_BELOW, 4096] {
            let payload: Vec<u8> = (0..length).map(|i| (i % 7) as u8).collect();
            let bytes = encode_policy(&Policy::opaque(payload.clone()));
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
                Ok(Policy::opaque(payload)),
                "length {length}"
            );
        }
    }

    #[test]
    fn the_header_follows_the_documented_layout() {
        let payload = patterned(1000);
        let bytes = encode_policy(&Policy::new(PolicyKind::TILE_WEIGHTS, payload.clone()));
        assert_eq!(&bytes[0..4], b"CRSP");
        assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), 1);
        assert_eq!(bytes[6], 1);
        assert_eq!(bytes[7], 0);
        let declared = u64::from_le_bytes(bytes[8..16].try_into().unwrap());
        assert_eq!(declared, 1000);
        assert_eq!(payload_in(&bytes), payload);
        let mut crc_input = bytes[0..16].to_vec();
        crc_input.extend_from_slice(&payload);
        let stored_crc = u32::from_le_bytes(bytes[16..20].try_into().unwrap());
        assert_eq!(stored_crc, crc32fast::hash(&crc_input));
    }

    #[test]
    fn hand_assembled_bytes_decode_to_their_kind_and_payload() {
        for kind in KINDS {
            let bytes = assemble(kind.byte(), 5, b"hello");
            assert_eq!(
                decode_policy(&bytes),
                Ok(Policy::new(kind, b"hello".to_vec()))
            );
        }
    }

    #[test]
    fn header_errors_are_typed() {
        let valid = encode_policy(&Policy::new(PolicyKind::Q_TABLE, patterned(40)));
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
        let mut trailing = encode_policy(&Policy::opaque(b"abc".to_vec()));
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
    fn corruptions_never_yield_another_policy() {
        // A compressed body (level 6, header 78 9C) and a stored one (header 78 01).
        for (policy, level_byte) in [
            (Policy::new(PolicyKind::Q_TABLE, patterned(1800)), 0x9C),
            (Policy::new(PolicyKind::Q_TABLE, patterned(60)), 0x01),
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
        let bytes = encode_policy(&Policy::new(PolicyKind::Q_TABLE, patterned(40)));
        assert_eq!(
            decode_tagged_policy(TILE_WEIGHTS_FORMAT_TAG, &bytes),
            Err(PolicyCodecError::FormatTagMismatch {
                declared: TILE_WEIGHTS_FORMAT_TAG.to_owned(),
                found: Q_TABLE_FORMAT_TAG
            })
        );
    }

    fn arbitrary_policy() -> impl Strategy<Value = Policy> {
        (1u8..=3, proptest::collection::vec(any::<u8>(), 0..1200)).prop_map(|(kind, payload)| {
            Policy::new(PolicyKind::from_byte(kind).expect("1..=3"), payload)
        })
    }

    /// What a decoder may return for any bytes: a typed error that says something, or a policy
    /// that is the exact content of the bytes (re-encoding it gives the same payload).
    pub(crate) fn assert_error_or_faithful(
        bytes: &[u8],
        decoded: Result<Policy, PolicyCodecError>,
    ) {
        match decoded {
            Err(error) => assert!(!error.to_string().is_empty()),
            Ok(policy) => {
                let again = encode_policy(&policy);
                assert_eq!(payload_in(&again), payload_in(bytes));
                assert_eq!(&again[..HEADER_LENGTH], &bytes[..HEADER_LENGTH]);
            }
        }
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
                prop_assert_eq!(policy.kind().format_tag(), tag);
            }
        }

        #[test]
        fn checksummed_random_payloads_decode_to_exactly_themselves(
            kind in 1u8..=3,
            payload in proptest::collection::vec(any::<u8>(), 0..600),
            understate in any::<bool>(),
        ) {
            // A correct header and checksum around any content: the envelope passes it on.
            let declared = payload.len() as u64 - u64::from(understate && !payload.is_empty());
            let bytes = assemble(kind, declared, &payload);
            let decoded = decode_policy(&bytes);
            if understate && !payload.is_empty() {
                prop_assert!(decoded.is_err());
            } else {
                let kind = PolicyKind::from_byte(kind).expect("1..=3");
                prop_assert_eq!(decoded, Ok(Policy::new(kind, payload)));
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
