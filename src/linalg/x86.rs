//! The AVX-512 and AVX2/FMA kernels, generated from one body by `simd_kernels!`, on the
//! [`Packed`](super::Packed) layout (columns aligned to 64 bytes, padded to a multiple of 8
//! rows with zeros).
//!
//! * `forward`: `y = W x` (and `s = (W ∘ W) v`). A block of `R` vectors of rows of `y` (and
//!   `s`) stays in registers while the kernel walks the columns: one broadcast of `x_j` (and
//!   `v_j`) and `R = 4` loads of `W` per column, for either product or both (one block
//!   height, so that `y` alone equals `y` with `s` bit for bit; blocks of 8 for one product
//!   alone gained 1 % on the cart-pole's 6-64-64-5 networks, not worth a second path); the
//!   rows left over take one vector at a time with four column-interleaved accumulators.
//!   Padding rows are computed and dropped.
//! * `transpose`: `o1 = Wᵀ L₁` (and `o2 = (W ∘ W)ᵀ L₂`), `L` thin. `J` columns of `W`
//!   against a group of `Q ≤ 4` columns of `L`: each load of `L` feeds `J` FMAs and each
//!   load of `W` up to `2Q`, with `U` vectors per step; `(J, U)` per ISA and `Q` keep up to
//!   24 (AVX-512) or 8 (AVX2) accumulators in registers. On this crate's 2-core benchmark
//!   machine one vector load costs about as much as two FMAs, so the loads per FMA, not the
//!   FMA count, set the speed: `J = 3` with the variance product gives 11 loads per 24 FMAs.
//!
//! Every function takes slices whose shapes the safe wrappers in the parent module check;
//! the pointer arithmetic below stays inside them (asserted at each entry).

macro_rules! simd_kernels {
    (
        $name:ident, $feature:literal, $vector:ty, $lanes:literal,
        $load:ident, $fmadd:ident, $mul:ident, $add:ident, $set1:ident, $zero:ident, $store:ident,
        $blocking:expr, $hsum:path
    ) => {
        pub(super) mod $name {
            use std::arch::x86_64::{$add, $fmadd, $load, $mul, $set1, $store, $vector, $zero};

            const LANES: usize = $lanes;
            /// `(J, U)` per group of `Q = 4, 3, 2, 1` columns of `L`: with the variance
            /// product (`JV`, `UV`) and without (`JP`, `UP`).
            const BLOCKING: ([usize; 4], [usize; 4], [usize; 4], [usize; 4]) = $blocking;
            const JV: [usize; 4] = BLOCKING.0;
            const UV: [usize; 4] = BLOCKING.1;
            const JP: [usize; 4] = BLOCKING.2;
            const UP: [usize; 4] = BLOCKING.3;

            /// `y = W x` with `mean = Some((x, y))` and `s = (W ∘ W) v` with
            /// `var = Some((v, s))`.
            ///
            /// # Safety
            /// The CPU supports the module's instruction set; `w` holds `cols` columns of
            /// `ld` values (`ld` a multiple of 8); `x`, `v` have `cols` values, `y`, `s` at
            /// most `ld` (and the same number when both are given).
            #[target_feature(enable = $feature)]
            pub(in crate::linalg) unsafe fn forward(
                w: &[f64],
                ld: usize,
                cols: usize,
                mean: Option<(&[f64], &mut [f64])>,
                var: Option<(&[f64], &mut [f64])>,
            ) {
                assert!(w.len() == ld * cols && ld % 8 == 0);
                if let Some((x, y)) = &mean {
                    assert!(x.len() == cols && y.len() <= ld);
                }
                if let Some((v, s)) = &var {
                    assert!(v.len() == cols && s.len() <= ld);
                }
                match (mean, var) {
                    (Some((x, y)), Some((v, s))) => {
                        assert_eq!(y.len(), s.len());
                        rows::<4, true, true>(w, ld, cols, x, v, y, s)
                    }
                    // One block height for all three, so that which rows the blocks and
                    // which the tail compute (in another summation order) does not depend
                    // on what else is computed: `s` alone equals `s` with `y`, bit for bit.
                    (Some((x, y)), None) => rows::<4, true, false>(w, ld, cols, x, &[], y, &mut []),
                    (None, Some((v, s))) => rows::<4, false, true>(w, ld, cols, &[], v, &mut [], s),
                    (None, None) => {}
                }
            }

            #[target_feature(enable = $feature)]
            #[inline]
            #[allow(clippy::too_many_arguments)]
            fn rows<const R: usize, const MEAN: bool, const VAR: bool>(
                w: &[f64],
                ld: usize,
                cols: usize,
                x: &[f64],
                v: &[f64],
                y: &mut [f64],
                s: &mut [f64],
            ) {
                let n = if MEAN { y.len() } else { s.len() };
                let mut r0 = 0;
                while r0 + R * LANES <= ld && r0 < n {
                    let (am, av) = row_block::<R, MEAN, VAR>(w, ld, cols, r0, x, v);
                    if MEAN {
                        keep(&am, r0, y);
                    }
                    if VAR {
                        keep(&av, r0, s);
                    }
                    r0 += R * LANES;
                }
                while r0 < n {
                    let (am, av) = row_vector::<MEAN, VAR>(w, ld, cols, r0, x, v);
                    if MEAN {
                        keep(&[am], r0, y);
                    }
                    if VAR {
                        keep(&[av], r0, s);
                    }
                    r0 += LANES;
                }
            }

            /// Stores the vectors for rows `r0..` into `out`, dropping padding rows.
            #[target_feature(enable = $feature)]
            #[inline]
            fn keep<const R: usize>(acc: &[$vector; R], r0: usize, out: &mut [f64]) {
                let mut lanes = [[0.0; LANES]; R];
                for t in 0..R {
                    // SAFETY: `lanes[t]` holds LANES values.
                    unsafe { $store(lanes[t].as_mut_ptr(), acc[t]) };
                }
                let valid = (out.len() - r0).min(R * LANES);
                out[r0..r0 + valid].copy_from_slice(&lanes.as_flattened()[..valid]);
            }

            /// Rows `r0..r0 + R · LANES` (`≤ ld`), `R` accumulators each for `y` and `s`.
            #[target_feature(enable = $feature)]
            #[inline]
            fn row_block<const R: usize, const MEAN: bool, const VAR: bool>(
                w: &[f64],
                ld: usize,
                cols: usize,
                r0: usize,
                x: &[f64],
                v: &[f64],
            ) -> ([$vector; R], [$vector; R]) {
                let mut am: [$vector; R] = [$zero(); R];
                let mut av: [$vector; R] = [$zero(); R];
                for j in 0..cols {
                    // SAFETY: column j starts at j·ld and rows r0..r0 + R·LANES ≤ ld.
                    let col = unsafe { w.as_ptr().add(j * ld + r0) };
                    let xj = if MEAN { $set1(x[j]) } else { $zero() };
                    let vj = if VAR { $set1(v[j]) } else { $zero() };
                    for t in 0..R {
                        // SAFETY: see `col`; t·LANES + LANES ≤ R·LANES.
                        let c = unsafe { $load(col.add(t * LANES)) };
                        if MEAN {
                            am[t] = $fmadd(c, xj, am[t]);
                        }
                        if VAR {
                            av[t] = $fmadd($mul(c, c), vj, av[t]);
                        }
                    }
                }
                (am, av)
            }

            /// Rows `r0..r0 + LANES` (`≤ ld`) with four column-interleaved accumulators.
            #[target_feature(enable = $feature)]
            #[inline]
            fn row_vector<const MEAN: bool, const VAR: bool>(
                w: &[f64],
                ld: usize,
                cols: usize,
                r0: usize,
                x: &[f64],
                v: &[f64],
            ) -> ($vector, $vector) {
                const K: usize = 4;
                let mut am: [$vector; K] = [$zero(); K];
                let mut av: [$vector; K] = [$zero(); K];
                for j in 0..cols {
                    // SAFETY: column j starts at j·ld and rows r0..r0 + LANES ≤ ld.
                    let c = unsafe { $load(w.as_ptr().add(j * ld + r0)) };
                    if MEAN {
                        am[j % K] = $fmadd(c, $set1(x[j]), am[j % K]);
                    }
                    if VAR {
                        av[j % K] = $fmadd($mul(c, c), $set1(v[j]), av[j % K]);
                    }
                }
                let sum = |a: [$vector; K]| $add($add(a[0], a[1]), $add(a[2], a[3]));
                (sum(am), sum(av))
            }

            /// `o1 = Wᵀ L₁` and, with `l2`, `o2 = (W ∘ W)ᵀ L₂`.
            ///
            /// # Safety
            /// The CPU supports the module's instruction set; `k` is a multiple of 8,
            /// `w.len() == k · m`, `l1.len() == k · r`, `o1.len() == ld_out · r` with
            /// `ld_out ≥ m`; with `l2`, the same for `l2` and `o2`.
            #[target_feature(enable = $feature)]
            #[allow(clippy::too_many_arguments)]
            pub(in crate::linalg) unsafe fn transpose(
                w: &[f64],
                k: usize,
                m: usize,
                r: usize,
                l1: &[f64],
                l2: Option<&[f64]>,
                o1: &mut [f64],
                o2: Option<&mut [f64]>,
                ld_out: usize,
            ) {
                assert!(k % 8 == 0 && w.len() == k * m && l1.len() == k * r);
                assert!(ld_out >= m && o1.len() == ld_out * r);
                let o2 = o2.unwrap_or(&mut []);
                if let Some(l2) = l2 {
                    assert!(l2.len() == l1.len() && o2.len() == o1.len());
                }
                let mut q0 = 0;
                while q0 < r {
                    let q = (r - q0).min(4);
                    let c = Columns {
                        w,
                        k,
                        m,
                        q0,
                        l1,
                        ld_out,
                    };
                    match (q, l2) {
                        (4, Some(l2)) => c.run::<4, true, { JV[0] }, { UV[0] }>(l2, o1, o2),
                        (3, Some(l2)) => c.run::<3, true, { JV[1] }, { UV[1] }>(l2, o1, o2),
                        (2, Some(l2)) => c.run::<2, true, { JV[2] }, { UV[2] }>(l2, o1, o2),
                        (_, Some(l2)) => c.run::<1, true, { JV[3] }, { UV[3] }>(l2, o1, o2),
                        (4, None) => c.run::<4, false, { JP[0] }, { UP[0] }>(&[], o1, o2),
                        (3, None) => c.run::<3, false, { JP[1] }, { UP[1] }>(&[], o1, o2),
                        (2, None) => c.run::<2, false, { JP[2] }, { UP[2] }>(&[], o1, o2),
                        (_, None) => c.run::<1, false, { JP[3] }, { UP[3] }>(&[], o1, o2),
                    }
                    q0 += q;
                }
            }

            /// `W` (`k × m`) and the columns of `L₁` from `q0` on.
            struct Columns<'a> {
                w: &'a [f64],
                k: usize,
                m: usize,
                q0: usize,
                l1: &'a [f64],
                ld_out: usize,
            }

            impl Columns<'_> {
                /// Output columns `q0..q0 + Q`: `J` columns of `W` at a time, then one.
                #[target_feature(enable = $feature)]
                #[inline]
                fn run<const Q: usize, const VAR: bool, const J: usize, const U: usize>(
                    &self,
                    l2: &[f64],
                    o1: &mut [f64],
                    o2: &mut [f64],
                ) {
                    let full = self.m - self.m % J;
                    for j in (0..full).step_by(J) {
                        self.block::<Q, VAR, J, U>(j, l2, o1, o2);
                    }
                    for j in full..self.m {
                        self.block::<Q, VAR, 1, U>(j, l2, o1, o2);
                    }
                }

                /// Columns `j0..j0 + J` of `W` against columns `q0..q0 + Q` of `L`, `U`
                /// vectors per step.
                #[target_feature(enable = $feature)]
                #[inline]
                fn block<const Q: usize, const VAR: bool, const J: usize, const U: usize>(
                    &self,
                    j0: usize,
                    l2: &[f64],
                    o1: &mut [f64],
                    o2: &mut [f64],
                ) {
                    let (k, q0, ld) = (self.k, self.q0, self.ld_out);
                    assert!(
                        (j0 + J) * k <= self.w.len()
                            && (q0 + Q) * k <= self.l1.len()
                            && (!VAR || (q0 + Q) * k <= l2.len()),
                        "transpose: block out of bounds"
                    );
                    let (pw, p1, p2) = (self.w.as_ptr(), self.l1.as_ptr(), l2.as_ptr());
                    let mut a1: [[[$vector; Q]; U]; J] = [[[$zero(); Q]; U]; J];
                    let mut a2: [[[$vector; Q]; U]; J] = [[[$zero(); Q]; U]; J];
                    let step = U * LANES;
                    let body = k - k % step;
                    let mut add = |u: usize, i: usize| {
                        let mut wv = [$zero(); J];
                        for c in 0..J {
                            // SAFETY: i + LANES ≤ k and (j0 + J)·k ≤ w.len() (asserted).
                            wv[c] = unsafe { $load(pw.add((j0 + c) * k + i)) };
                        }
                        for q in 0..Q {
                            let off = (q0 + q) * k + i;
                            // SAFETY: off + LANES ≤ (q0 + Q)·k ≤ len (asserted above).
                            let l = unsafe { $load(p1.add(off)) };
                            for c in 0..J {
                                a1[c][u][q] = $fmadd(wv[c], l, a1[c][u][q]);
                            }
                            if VAR {
                                // SAFETY: as for `l1`.
                                let l = unsafe { $load(p2.add(off)) };
                                for c in 0..J {
                                    a2[c][u][q] = $fmadd($mul(wv[c], wv[c]), l, a2[c][u][q]);
                                }
                            }
                        }
                    };
                    for i in (0..body).step_by(step) {
                        for u in 0..U {
                            add(u, i + u * LANES);
                        }
                    }
                    for i in (body..k).step_by(LANES) {
                        add(0, i);
                    }
                    for c in 0..J {
                        for q in 0..Q {
                            let at = (q0 + q) * ld + j0 + c;
                            o1[at] = $hsum((0..U).fold($zero(), |s, u| $add(s, a1[c][u][q])));
                            if VAR {
                                o2[at] = $hsum((0..U).fold($zero(), |s, u| $add(s, a2[c][u][q])));
                            }
                        }
                    }
                }
            }
        }
    };
}

simd_kernels!(
    avx512,
    "avx512f",
    __m512d,
    8,
    _mm512_loadu_pd,
    _mm512_fmadd_pd,
    _mm512_mul_pd,
    _mm512_add_pd,
    _mm512_set1_pd,
    _mm512_setzero_pd,
    _mm512_storeu_pd,
    // (J, U) for Q = 4, 3, 2, 1 columns of L, with and without the variance product:
    // J·U·Q·(1 + var) ≤ 24 of the 32 vector registers hold accumulators.
    ([3, 4, 4, 4], [1, 1, 1, 2], [4, 4, 4, 4], [1, 1, 2, 4]),
    super::hsum512
);

simd_kernels!(
    avx2,
    "avx2,fma",
    __m256d,
    4,
    _mm256_loadu_pd,
    _mm256_fmadd_pd,
    _mm256_mul_pd,
    _mm256_add_pd,
    _mm256_set1_pd,
    _mm256_setzero_pd,
    _mm256_storeu_pd,
    // (J, U) as above, with at most 8 accumulators in the 16 vector registers.
    ([1, 1, 2, 2], [1, 1, 1, 2], [2, 2, 2, 4], [1, 1, 2, 2]),
    super::hsum256
);

/// The sum of the lanes of an AVX-512 vector.
#[target_feature(enable = "avx512f")]
#[inline]
fn hsum512(v: std::arch::x86_64::__m512d) -> f64 {
    std::arch::x86_64::_mm512_reduce_add_pd(v)
}

/// The sum of the lanes of an AVX vector.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn hsum256(v: std::arch::x86_64::__m256d) -> f64 {
    use std::arch::x86_64::{
        _mm_add_pd, _mm_add_sd, _mm_cvtsd_f64, _mm_unpackhi_pd, _mm256_castpd256_pd128,
        _mm256_extractf128_pd,
    };
    let pair = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd::<1>(v));
    _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)))
}
