//! SAD kernels: a portable scalar one and an x86-64 AVX2 one chosen at run time.
//!
//! Both fill the same table of sums of absolute differences and must agree bit for bit; the tests
//! below and the Python reference tests check that.

/// Which SAD implementation runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// Portable Rust, for every target.
    Scalar,
    /// AVX2 (`vpsadbw`), only where the CPU reports it.
    Simd,
}

impl Kernel {
    /// The fastest kernel this CPU supports.
    pub fn auto() -> Self {
        if simd_available() {
            Kernel::Simd
        } else {
            Kernel::Scalar
        }
    }
}

/// Whether this CPU can run [`Kernel::Simd`].
pub fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The geometry of one scan: a `block × block` template against an `nx × ny` grid of candidate
/// positions in the searched image, one pixel apart.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Scan {
    /// Side of the square block in pixels.
    pub block: usize,
    /// Row stride of the template buffer.
    pub t_stride: usize,
    /// Row stride of the searched buffer.
    pub s_stride: usize,
    /// Number of horizontal candidate positions.
    pub nx: usize,
    /// Number of vertical candidate positions.
    pub ny: usize,
    /// Row stride of the output table.
    pub out_stride: usize,
}

/// Fills `out[j * out_stride + i]` with the SAD between the template whose top-left pixel is
/// `t[0]` and the searched block whose top-left pixel is `s[j * s_stride + i]`.
///
/// The slices must hold every pixel touched; this is checked once (a violation is a bug in the
/// caller, never a consequence of user input).
pub(crate) fn scan_window(kernel: Kernel, t: &[u8], s: &[u8], scan: Scan, out: &mut [u32]) {
    let Scan {
        block,
        t_stride,
        s_stride,
        nx,
        ny,
        out_stride,
    } = scan;
    if nx == 0 || ny == 0 || block == 0 {
        return;
    }
    assert!(
        t.len() >= (block - 1) * t_stride + block,
        "template slice too short"
    );
    assert!(
        s.len() >= (ny + block - 2) * s_stride + nx - 1 + block,
        "search slice too short"
    );
    assert!(
        out.len() >= (ny - 1) * out_stride + nx,
        "output table too short"
    );
    match kernel {
        Kernel::Scalar => scan_scalar(t, s, scan, out),
        Kernel::Simd => {
            #[cfg(target_arch = "x86_64")]
            {
                if simd_available() {
                    // SAFETY: AVX2 is present, and the asserts above bound every access.
                    unsafe { avx2::scan(t.as_ptr(), s.as_ptr(), scan, out.as_mut_ptr()) };
                    return;
                }
            }
            scan_scalar(t, s, scan, out)
        }
    }
}

/// Each row's smallest entry of `table` (rows of `nx`) into `out`, one per row (`u32::MAX` for
/// an empty row). With [`Kernel::Simd`] compiled for AVX2 (`vpminud`, eight entries at a
/// time; the baseline x86-64 target has no unsigned 32-bit minimum): the same minima.
pub(crate) fn row_minima(kernel: Kernel, table: &[u32], nx: usize, out: &mut [u32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if kernel == Kernel::Simd && simd_available() {
            // SAFETY: AVX2 is present; the function is safe code compiled for it.
            unsafe { avx2::row_minima(table, nx, out) };
            return;
        }
    }
    let _ = kernel;
    row_minima_plain(table, nx, out);
}

#[inline(always)]
fn row_minima_plain(table: &[u32], nx: usize, out: &mut [u32]) {
    if nx == 0 {
        out.fill(u32::MAX);
        return;
    }
    for (m, row) in out.iter_mut().zip(table.chunks_exact(nx)) {
        *m = row.iter().copied().min().unwrap_or(u32::MAX);
    }
}

fn scan_scalar(t: &[u8], s: &[u8], scan: Scan, out: &mut [u32]) {
    let b = scan.block;
    for j in 0..scan.ny {
        for i in 0..scan.nx {
            let mut sum = 0u32;
            for r in 0..b {
                let trow = &t[r * scan.t_stride..r * scan.t_stride + b];
                let start = (j + r) * scan.s_stride + i;
                let srow = &s[start..start + b];
                sum += trow
                    .iter()
                    .zip(srow)
                    .map(|(a, c)| u32::from(a.abs_diff(*c)))
                    .sum::<u32>();
            }
            out[j * scan.out_stride + i] = sum;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::Scan;
    use core::arch::x86_64::*;

    /// [`super::row_minima_plain`] compiled for AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn row_minima(table: &[u32], nx: usize, out: &mut [u32]) {
        super::row_minima_plain(table, nx, out)
    }

    /// Horizontal sum of the four 64-bit lanes (each holds a partial SAD).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn hsum(acc: __m256i) -> u32 {
        let lo = _mm256_castsi256_si128(acc);
        let hi = _mm256_extracti128_si256::<1>(acc);
        let s = _mm_add_epi64(lo, hi);
        let s = _mm_add_epi64(s, _mm_unpackhi_epi64(s, s));
        _mm_cvtsi128_si32(s) as u32
    }

    /// Two 16-byte rows, `row` and `row + stride`, in one register.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn load_row_pair(row: *const u8, stride: usize) -> __m256i {
        // SAFETY: the caller guarantees 16 readable bytes at both rows.
        unsafe { _mm256_loadu2_m128i(row.add(stride) as *const __m128i, row as *const __m128i) }
    }

    /// # Safety
    /// AVX2 must be available and every touched pixel inside the buffers (see `scan_window`).
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn scan(t: *const u8, s: *const u8, scan: Scan, out: *mut u32) {
        // SAFETY: forwarded from the caller.
        unsafe {
            if scan.block == 16 {
                scan16(t, s, scan, out)
            } else {
                scan_any(t, s, scan, out)
            }
        }
    }

    /// The paper's 16×16 block: the template stays in eight registers, two rows each. Eight
    /// horizontal candidates at a time with `vmpsadbw` (eight 4-byte SADs per lane and
    /// instruction: about 1.6× the candidates per second of one `vpsadbw` sum per candidate on
    /// this project's machine), the rest one by one.
    #[target_feature(enable = "avx2")]
    unsafe fn scan16(t: *const u8, s: *const u8, scan: Scan, out: *mut u32) {
        // SAFETY: bounds were checked by `scan_window` for block = 16.
        unsafe {
            let mut rows = [_mm256_setzero_si256(); 8];
            for (k, row) in rows.iter_mut().enumerate() {
                *row = load_row_pair(t.add(2 * k * scan.t_stride), scan.t_stride);
            }
            let ss = scan.s_stride;
            for j in 0..scan.ny {
                let mut i = 0;
                // Candidates i..i+8 load bytes i..i+24 of each searched row (the last one
                // unused); `scan_window` checked bytes up to nx − 1 + 15 of the last row.
                while i + 9 <= scan.nx {
                    let base = s.add(j * ss + i);
                    let sums = eight16(&rows, base, ss);
                    _mm256_storeu_si256(out.add(j * scan.out_stride + i) as *mut __m256i, sums);
                    i += 8;
                }
                while i < scan.nx {
                    let base = s.add(j * ss + i);
                    let mut acc = _mm256_setzero_si256();
                    for (k, row) in rows.iter().enumerate() {
                        let cand = load_row_pair(base.add(2 * k * ss), ss);
                        acc = _mm256_add_epi64(acc, _mm256_sad_epu8(*row, cand));
                    }
                    *out.add(j * scan.out_stride + i) = hsum(acc);
                    i += 1;
                }
            }
        }
    }

    /// The SADs of the 16×16 template `rows` (row pairs) against the eight blocks whose
    /// top-left pixels are `base .. base + 8`, as eight u32.
    ///
    /// `vmpsadbw` compares one 4-byte quad of the template with the searched bytes at offsets
    /// 0..8 of a 4-byte-aligned window; four of them (quads 0–3) make a 16-byte row. Each lane
    /// sums its eight rows in u16 (at most 8 × 16 × 255 = 32 640), the two lanes in u32.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn eight16(rows: &[__m256i; 8], base: *const u8, ss: usize) -> __m256i {
        // SAFETY: the caller guarantees bytes base .. base + 24 of 16 rows.
        unsafe {
            let mut acc = _mm256_setzero_si256();
            for (k, row) in rows.iter().enumerate() {
                let a0 = load_row_pair(base.add(2 * k * ss), ss); // bytes 0..16
                let a1 = load_row_pair(base.add(2 * k * ss + 8), ss); // bytes 8..24
                                                                      // The immediate repeats each lane's selector (window offset 0 or 4 bytes,
                                                                      // template quad) for the other lane.
                acc = _mm256_add_epi16(acc, _mm256_mpsadbw_epu8::<0b000_000>(a0, *row));
                acc = _mm256_add_epi16(acc, _mm256_mpsadbw_epu8::<0b101_101>(a0, *row));
                acc = _mm256_add_epi16(acc, _mm256_mpsadbw_epu8::<0b010_010>(a1, *row));
                acc = _mm256_add_epi16(acc, _mm256_mpsadbw_epu8::<0b111_111>(a1, *row));
            }
            let lo = _mm256_cvtepu16_epi32(_mm256_castsi256_si128(acc));
            let hi = _mm256_cvtepu16_epi32(_mm256_extracti128_si256::<1>(acc));
            _mm256_add_epi32(lo, hi)
        }
    }

    /// Any block size: 32-byte, then 16-byte chunks per row, then a scalar tail.
    #[target_feature(enable = "avx2")]
    unsafe fn scan_any(t: *const u8, s: *const u8, scan: Scan, out: *mut u32) {
        let b = scan.block;
        // SAFETY: bounds were checked by `scan_window`.
        unsafe {
            for j in 0..scan.ny {
                for i in 0..scan.nx {
                    let base = s.add(j * scan.s_stride + i);
                    let mut acc = _mm256_setzero_si256();
                    let mut acc16 = _mm_setzero_si128();
                    let mut tail = 0u32;
                    for r in 0..b {
                        let trow = t.add(r * scan.t_stride);
                        let srow = base.add(r * scan.s_stride);
                        let mut c = 0;
                        while c + 32 <= b {
                            let a = _mm256_loadu_si256(trow.add(c) as *const __m256i);
                            let d = _mm256_loadu_si256(srow.add(c) as *const __m256i);
                            acc = _mm256_add_epi64(acc, _mm256_sad_epu8(a, d));
                            c += 32;
                        }
                        if c + 16 <= b {
                            let a = _mm_loadu_si128(trow.add(c) as *const __m128i);
                            let d = _mm_loadu_si128(srow.add(c) as *const __m128i);
                            acc16 = _mm_add_epi64(acc16, _mm_sad_epu8(a, d));
                            c += 16;
                        }
                        while c < b {
                            tail += u32::from((*trow.add(c)).abs_diff(*srow.add(c)));
                            c += 1;
                        }
                    }
                    let acc16 = _mm_add_epi64(acc16, _mm_unpackhi_epi64(acc16, acc16));
                    let sum16 = _mm_cvtsi128_si32(acc16) as u32;
                    *out.add(j * scan.out_stride + i) = hsum(acc) + sum16 + tail;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random image (xorshift), so tests need no extra crates.
    pub(crate) fn noise(len: usize, seed: u64) -> Vec<u8> {
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect()
    }

    fn table(kernel: Kernel, block: usize, w: usize, h: usize, seed: u64) -> Vec<u32> {
        let t = noise(w * h, seed);
        let s = noise(w * h, seed + 1);
        let nx = w - block + 1;
        let ny = h - block + 1;
        let mut out = vec![0; nx * ny];
        let scan = Scan {
            block,
            t_stride: w,
            s_stride: w,
            nx,
            ny,
            out_stride: nx,
        };
        scan_window(kernel, &t, &s, scan, &mut out);
        out
    }

    #[test]
    fn scalar_matches_hand_computed_sad() {
        // 2x2 block against a 3x2 searched image: two candidates.
        let t = [10u8, 20, 30, 40];
        let s = [10u8, 25, 0, 30, 40, 255];
        let mut out = [0u32; 2];
        let scan = Scan {
            block: 2,
            t_stride: 2,
            s_stride: 3,
            nx: 2,
            ny: 1,
            out_stride: 2,
        };
        scan_window(Kernel::Scalar, &t, &s, scan, &mut out);
        // candidate 0: |10-10|+|20-25|+|30-30|+|40-40| = 5
        // candidate 1: |10-25|+|20-0|+|30-40|+|40-255| = 15+20+10+215 = 260
        assert_eq!(out, [5, 260]);
    }

    #[test]
    fn simd_equals_scalar_for_many_block_sizes() {
        for block in [1usize, 2, 3, 7, 15, 16, 17, 31, 32, 33, 48, 64] {
            let (w, h) = (block + 9, block + 5);
            for seed in 0..3 {
                assert_eq!(
                    table(Kernel::Scalar, block, w, h, seed),
                    table(Kernel::Simd, block, w, h, seed),
                    "block {block} seed {seed}"
                );
            }
        }
    }

    #[test]
    fn simd_equals_scalar_on_the_pipelines_windows() {
        // 16 px blocks over the fine (17 × 9) and coarse (81 × 9) windows, and widths around
        // the eight-at-a-time chunks.
        for (nx, ny) in [
            (17usize, 9usize),
            (81, 9),
            (7, 3),
            (8, 2),
            (9, 2),
            (16, 1),
            (23, 4),
        ] {
            let (w, h) = (nx + 15, ny + 15);
            for seed in 0..3 {
                assert_eq!(
                    table(Kernel::Scalar, 16, w, h, seed),
                    table(Kernel::Simd, 16, w, h, seed),
                    "{nx} x {ny} seed {seed}"
                );
            }
        }
    }

    #[test]
    fn sixteen_px_blocks_of_extreme_values_do_not_overflow() {
        // The largest SAD (16 · 16 · 255) at every candidate of a window wider than eight.
        let (nx, ny) = (20, 3);
        let t = vec![0u8; 16 * 16];
        let s = vec![255u8; (ny + 15) * (nx + 15)];
        let scan = Scan {
            block: 16,
            t_stride: 16,
            s_stride: nx + 15,
            nx,
            ny,
            out_stride: nx,
        };
        for kernel in [Kernel::Scalar, Kernel::Simd] {
            let mut out = vec![0u32; nx * ny];
            scan_window(kernel, &t, &s, scan, &mut out);
            assert!(out.iter().all(|&v| v == 255 * 256), "{kernel:?}");
        }
    }

    #[test]
    fn extreme_values_do_not_overflow() {
        let b = 64;
        let t = vec![0u8; b * b];
        let s = vec![255u8; b * b];
        let scan = Scan {
            block: b,
            t_stride: b,
            s_stride: b,
            nx: 1,
            ny: 1,
            out_stride: 1,
        };
        for kernel in [Kernel::Scalar, Kernel::Simd] {
            let mut out = [0u32];
            scan_window(kernel, &t, &s, scan, &mut out);
            assert_eq!(out[0], 255 * 64 * 64);
        }
    }
}
