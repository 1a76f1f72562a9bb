//! Tile coding of Block Dude's 8 features: 6 tilings over all 8 features jointly, tile width 0.1.
//!
//! Tiling `k` (0..6) is shifted by `k/6 · 0.1` in every dimension. The coordinate of feature value
//! `x` in tiling `k` is, computed in IEEE-754 double precision,
//!
//! ```text
//! c = floor(f64(x) * 10.0 + (6 - k) / 6.0)        clamped to 0..=15
//! ```
//!
//! (`(6 - k) / 6.0` is one double division; the product and the sum round once each). This is
//! `floor((x − k/6 · 0.1) / 0.1) + 1`: tiling `k`'s grid is shifted by `k/6 · 0.1`, and the `+ 1`
//! keeps coordinates non-negative.
//!
//! **Range.** For `x` in `[0, 1]`: `10x` is in `[0, 10]` (10·1.0 is exact and rounding is monotone)
//! and `(6 - k)/6` is in `[1/6, 1]`, so the sum is in `[1/6, 11]` and `c` is in `0..=11` — four
//! bits suffice. The clamp only matters for values outside `[0, 1]` (NaN maps to 0).
//!
//! **Tile key.** A tile is identified by its tiling and its 8 coordinates, packed into a `u64`:
//!
//! ```text
//! key = k << 32  |  c[7] << 28  |  c[6] << 24  |  ...  |  c[1] << 4  |  c[0]
//! ```
//!
//! Bits 0..32 hold the 8 four-bit coordinates (feature `d` in bits `4d..4d+4`), bits 32..35 the
//! tiling. Distinct (tiling, coordinates) give distinct keys, so the coding has no collisions; the
//! key is also what the policy format stores (`docs/policy-format.md`).

/// Number of features tile-coded jointly (Block Dude's feature vector).
pub const FEATURE_COUNT: usize = 8;
/// Number of tilings.
pub const TILING_COUNT: usize = 6;
/// Tiles per unit of feature value (the reciprocal of the tile width 0.1).
pub const TILES_PER_UNIT: f64 = 10.0;
/// Largest coordinate a tile key can hold (4 bits).
pub const MAX_COORDINATE: u64 = 15;
/// Largest coordinate a feature in `[0, 1]` gives (see **Range**): Block Dude's features all are,
/// so a tile key with a larger coordinate is one its learner cannot produce.
pub const MAX_FEATURE_COORDINATE: u64 = 11;

/// The tile coder: stateless, a value so that callers can hold one next to their weights.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TileCoding;

impl TileCoding {
    /// The coder with the fixed Block Dude layout (6 tilings, width 0.1, offsets k/6 · 0.1).
    pub fn new() -> Self {
        Self
    }

    /// The key of the one active tile in each tiling, tiling 0 first.
    ///
    /// The hottest function of Block Dude learning: the shifts are constants, and the loops have
    /// constant bounds, so the compiler unrolls them (a build that kept the division and the loop
    /// ran the Block Dude learner ~15 % slower).
    #[inline]
    pub fn active_tiles(&self, features: &[f32; FEATURE_COUNT]) -> [u64; TILING_COUNT] {
        let scaled = features.map(|value| f64::from(value) * TILES_PER_UNIT);
        let mut keys = [0u64; TILING_COUNT];
        for (tiling, key) in keys.iter_mut().enumerate() {
            *key = (tiling as u64) << (4 * FEATURE_COUNT);
            for (dimension, &value) in scaled.iter().enumerate() {
                *key |= coordinate(value + SHIFTS[tiling]) << (4 * dimension);
            }
        }
        keys
    }
}

/// `(6 - k) / 6.0` for each tiling `k`, each one double division as in the module docs.
const SHIFTS: [f64; TILING_COUNT] = {
    let mut shifts = [0.0; TILING_COUNT];
    let mut tiling = 0;
    while tiling < TILING_COUNT {
        shifts[tiling] = (TILING_COUNT - tiling) as f64 / TILING_COUNT as f64;
        tiling += 1;
    }
    shifts
};

/// `floor(scaled)` clamped to `0..=MAX_COORDINATE`: the value is clamped to `[0, 15]` first (NaN
/// becomes 0), and on that range truncation is floor.
fn coordinate(scaled: f64) -> u64 {
    let clamped = scaled.max(0.0).min(MAX_COORDINATE as f64);
    u64::from(clamped as u32)
}

/// Packs a tiling and 8 coordinates (each ≤ [`MAX_COORDINATE`]) into a tile key.
pub fn pack_key(tiling: usize, coordinates: &[u64; FEATURE_COUNT]) -> u64 {
    let mut key = (tiling as u64) << (4 * FEATURE_COUNT);
    for (dimension, &coordinate) in coordinates.iter().enumerate() {
        key |= (coordinate & MAX_COORDINATE) << (4 * dimension);
    }
    key
}

/// The tiling of a tile key (bits 32..).
pub fn tiling_of_key(key: u64) -> usize {
    (key >> (4 * FEATURE_COUNT)) as usize
}

/// True if `key` is one [`TileCoding::active_tiles`] gives for features in `[0, 1]`: a tiling
/// below [`TILING_COUNT`], no bit above the tiling, and every coordinate at most
/// [`MAX_FEATURE_COORDINATE`].
pub fn is_feature_tile(key: u64) -> bool {
    tiling_of_key(key) < TILING_COUNT
        && coordinates_of_key(key)
            .iter()
            .all(|&coordinate| coordinate <= MAX_FEATURE_COORDINATE)
}

/// The 8 coordinates of a tile key.
pub fn coordinates_of_key(key: u64) -> [u64; FEATURE_COUNT] {
    std::array::from_fn(|dimension| (key >> (4 * dimension)) & MAX_COORDINATE)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use rustc_hash::FxHashSet;

    #[test]
    fn zero_features_sit_in_coordinate_one_of_tiling_zero_and_zero_elsewhere() {
        let keys = TileCoding::new().active_tiles(&[0.0; 8]);
        for (tiling, &key) in keys.iter().enumerate() {
            assert_eq!(tiling_of_key(key), tiling);
            let expected = if tiling == 0 { 1 } else { 0 };
            assert_eq!(coordinates_of_key(key), [expected; 8]);
        }
    }

    #[test]
    fn tilings_are_offset_by_a_sixth_of_a_tile() {
        // x = 0.05: 10x = 0.5, so tilings k with (6 - k)/6 ≥ 0.5, i.e. k ≤ 3, reach coordinate 1;
        // the others (shift < 0.5) stay in coordinate 0. Tiling k's boundary sits at k/60 − 0.1 + j/10.
        let coding = TileCoding::new();
        let mut features = [0.0f32; 8];
        features[2] = 0.05;
        let keys = coding.active_tiles(&features);
        let third: Vec<u64> = keys.iter().map(|&key| coordinates_of_key(key)[2]).collect();
        assert_eq!(third, vec![1, 1, 1, 1, 0, 0]);
        // The zero features keep their coordinates (1 in tiling 0, 0 in the others).
        for (tiling, key) in keys.into_iter().enumerate() {
            let coordinates = coordinates_of_key(key);
            for (dimension, &coordinate) in coordinates.iter().enumerate() {
                if dimension != 2 {
                    assert_eq!(coordinate, u64::from(tiling == 0));
                }
            }
        }
    }

    #[test]
    fn coordinates_of_features_in_the_unit_range_are_within_zero_to_eleven() {
        let coding = TileCoding::new();
        let mut rng = Rng::new(4);
        for trial in 0..10_000 {
            let features: [f32; 8] = std::array::from_fn(|d| match (trial + d) % 4 {
                0 => 0.0,
                1 => 1.0,
                _ => rng.next_f64() as f32,
            });
            for key in coding.active_tiles(&features) {
                for coordinate in coordinates_of_key(key) {
                    assert!((0..=11).contains(&coordinate), "{features:?}");
                }
                assert!(is_feature_tile(key), "{features:?}");
            }
        }
        let ones = coding.active_tiles(&[1.0; 8]);
        assert_eq!(coordinates_of_key(ones[0]), [11; 8]);
        assert_eq!(coordinates_of_key(ones[5]), [10; 8]);
    }

    #[test]
    fn keys_with_a_coordinate_above_eleven_or_a_seventh_tiling_are_not_feature_tiles() {
        assert!(is_feature_tile(pack_key(5, &[11; 8])));
        let mut coordinates = [0; 8];
        coordinates[7] = 12;
        assert!(!is_feature_tile(pack_key(0, &coordinates)));
        assert!(!is_feature_tile(pack_key(TILING_COUNT, &[0; 8])));
        assert!(!is_feature_tile(1 << 40));
    }

    #[test]
    fn packing_is_injective() {
        // Unpacking inverts packing for every tiling and random 4-bit coordinates.
        let mut rng = Rng::new(8);
        for _ in 0..10_000 {
            let tiling = rng.below(TILING_COUNT);
            let coordinates: [u64; 8] = std::array::from_fn(|_| rng.below(16) as u64);
            let key = pack_key(tiling, &coordinates);
            assert_eq!(tiling_of_key(key), tiling);
            assert_eq!(coordinates_of_key(key), coordinates);
        }
    }

    #[test]
    fn vectors_a_quarter_apart_share_no_tile() {
        let coding = TileCoding::new();
        let mut seen = FxHashSet::default();
        let grid = [0.0f32, 0.25, 0.5, 1.0];
        for a in grid {
            for b in grid {
                let keys = coding.active_tiles(&[a, b, 0.0, 1.0, 0.0, 0.0, 0.3, 0.7]);
                seen.extend(keys);
            }
        }
        assert_eq!(seen.len(), 16 * TILING_COUNT);
    }

    #[test]
    fn out_of_range_values_saturate_instead_of_colliding_across_fields() {
        let coding = TileCoding::new();
        let features = [f32::NAN, -3.0, 7.5, f32::INFINITY, 0.0, 0.0, 0.0, 0.0];
        for (tiling, key) in coding.active_tiles(&features).into_iter().enumerate() {
            let coordinates = coordinates_of_key(key);
            assert_eq!(&coordinates[..4], &[0, 0, 15, 15]);
            assert_eq!(tiling_of_key(key), tiling);
        }
    }
}
