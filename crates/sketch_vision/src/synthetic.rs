//! Deterministic synthetic texture for tests and benchmarks: value noise that SAD can match.

/// Smooth value noise in `0.0..=255.0`: a hash per 4-pixel lattice point, bilinearly
/// interpolated. Band-limited (no detail finer than about 4 px) and not periodic, so a wide
/// search has one true match; `seed` gives each layer of a scene its own texture.
pub fn value_noise(x: i64, y: i64, seed: u64) -> f64 {
    let lattice = |i: i64, j: i64| {
        let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ seed.wrapping_mul(0x1656_67B1_9E37_79F9);
        h ^= h >> 29;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 32;
        (h & 0xff) as f64
    };
    let (i, j) = (x.div_euclid(4), y.div_euclid(4));
    let (fx, fy) = (x.rem_euclid(4) as f64 / 4.0, y.rem_euclid(4) as f64 / 4.0);
    let top = lattice(i, j) * (1.0 - fx) + lattice(i + 1, j) * fx;
    let bottom = lattice(i, j + 1) * (1.0 - fx) + lattice(i + 1, j + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}
