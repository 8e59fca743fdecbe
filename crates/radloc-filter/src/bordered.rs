//! Symmetric positive definite systems whose matrix is a banded block
//! bordered by a few dense rows and columns:
//!
//! ```text
//!     H = [ A   B ]    A: m × m, banded (A_ij = 0 for |i − j| > w),
//!         [ Bᵀ  C ]    B: m × n, C: n × n, both dense, n small.
//! ```
//!
//! The refinement's normal matrix has this shape: the background bumps
//! form A (a reading couples only bumps within a few widths of each other,
//! so in grid order A is banded), the mean background and the sources'
//! parameters the border (every reading may couple them with everything).
//! Factorising H densely costs (m + n)³/6 multiply-adds; by blocks it costs
//! about m w²/2 (the banded Cholesky A = L Lᵀ) + m w n (Y = L⁻¹ B) + m n²/2
//! (the Schur complement S = C − Yᵀ Y) + n³/6 (S's dense Cholesky). On the
//! large field (m = 782, w ≈ 150, n = 16) that is about 30 times less.
//!
//! References: Golub & Van Loan, *Matrix Computations* (4th ed., 2013),
//! §4.3.5 (banded Cholesky) and §3.2.10 (block elimination, the Schur
//! complement).

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};
use radloc_core::math::Real;
use wide::f64x4;

/// The lower triangles of A (its band), B and C of a bordered system,
/// to be accumulated and then factorised.
#[derive(Debug, Clone)]
pub struct Bordered {
    m: usize,
    n: usize,
    w: usize,
    /// Row i holds A_(i, i−w..=i) at `i·(w+1) + (j + w − i)`; the slots
    /// of columns below 0 stay 0.
    band: Vec<Real>,
    /// B row-major: B_(i, c) at `i·n + c` (a reading adds to whole rows).
    border: Vec<Real>,
    /// C row-major, lower triangle used: C_(r, c), r ≥ c, at `r·n + c`.
    corner: Vec<Real>,
}

/// The factors of a [`Bordered`] system.
#[derive(Debug, Clone)]
pub struct BorderedFactor {
    m: usize,
    n: usize,
    w: usize,
    /// L of A = L Lᵀ, stored as [`Bordered::band`].
    band: Vec<Real>,
    /// Y = L⁻¹ B, column-major.
    y: Vec<Real>,
    /// The Cholesky factor of S = C − Yᵀ Y.
    schur: Cholesky<Real, Dyn>,
}

impl Bordered {
    /// A zero system with a banded block of order `m` and half-bandwidth
    /// `w` and a border of `n` rows and columns.
    pub fn zeros(m: usize, n: usize, w: usize) -> Self {
        let w = w.min(m.saturating_sub(1));
        Self {
            m,
            n,
            w,
            band: vec![0.0; m * (w + 1)],
            border: vec![0.0; m * n],
            corner: vec![0.0; n * n],
        }
    }

    pub fn half_bandwidth(&self) -> usize {
        self.w
    }

    /// A_ij += v, for i ≥ j within the band.
    #[inline]
    pub fn add_band(&mut self, i: usize, j: usize, v: Real) {
        debug_assert!(i >= j && i - j <= self.w && i < self.m);
        self.band[i * (self.w + 1) + j + self.w - i] += v;
    }

    /// Row i of A's band: A_(i, i−w..=i), mutable (slot k is column
    /// i − w + k).
    #[inline]
    pub fn band_row_mut(&mut self, i: usize) -> &mut [Real] {
        let s = self.w + 1;
        &mut self.band[i * s..(i + 1) * s]
    }

    /// self += other, entry by entry (the same shape).
    pub fn add(&mut self, other: &Bordered) {
        debug_assert!((self.m, self.n, self.w) == (other.m, other.n, other.w));
        for (a, b) in [
            (&mut self.band, &other.band),
            (&mut self.border, &other.border),
            (&mut self.corner, &other.corner),
        ] {
            for (x, &y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
    }

    /// B_(i, c) += v (for tests; the refinement adds whole rows).
    #[cfg(test)]
    fn add_border(&mut self, i: usize, c: usize, v: Real) {
        self.border[i * self.n + c] += v;
    }

    /// B_(i, c) += s · v_c for every c (v of length n).
    #[inline]
    pub fn add_border_row(&mut self, i: usize, s: Real, v: &[Real]) {
        let n = self.n;
        for (b, &vc) in self.border[i * n..(i + 1) * n].iter_mut().zip(v) {
            *b += s * vc;
        }
    }

    /// C_(r, c) += v, for r ≥ c.
    #[inline]
    pub fn add_corner(&mut self, r: usize, c: usize, v: Real) {
        debug_assert!(r >= c);
        self.corner[r * self.n + c] += v;
    }

    /// H as a dense symmetric matrix, A's block first.
    #[cfg(test)]
    pub(crate) fn to_dense(&self) -> DMatrix<Real> {
        let (m, n, w) = (self.m, self.n, self.w);
        let mut h = DMatrix::zeros(m + n, m + n);
        for i in 0..m {
            for j in i.saturating_sub(w)..=i {
                let v = self.band[i * (w + 1) + j + w - i];
                h[(i, j)] = v;
                h[(j, i)] = v;
            }
            for c in 0..n {
                let v = self.border[i * n + c];
                h[(i, m + c)] = v;
                h[(m + c, i)] = v;
            }
        }
        for r in 0..n {
            for c in 0..=r {
                let v = self.corner[r * n + c];
                h[(m + r, m + c)] = v;
                h[(m + c, m + r)] = v;
            }
        }
        h
    }

    /// A's band with every diagonal entry d raised by `lm · max(d, 1e-12)`.
    fn damped_band(&self, lm: Real) -> Vec<Real> {
        let s = self.w + 1;
        let mut l = self.band.clone();
        for i in 0..self.m {
            let d = l[i * s + self.w];
            l[i * s + self.w] = d + lm * d.max(1e-12);
        }
        l
    }

    /// The factors of H with every diagonal entry d raised by
    /// `lm · max(d, 1e-12)` (Levenberg-Marquardt's damping; 0 for none).
    /// `None` when the damped H is not positive definite.
    pub fn factor(&self, lm: Real) -> Option<BorderedFactor> {
        let (m, n, w) = (self.m, self.n, self.w);
        let s = w + 1;
        let mut l = self.damped_band(lm);
        // 1/L_jj, so that the entries below a diagonal one are products.
        let mut inv = vec![0.0; m];
        // Row by row (Cholesky-Banachiewicz): L_ij for j = i−w..=i from
        // the rows above, each a dot product of two contiguous slices that
        // start at column j0 = i − w (or 0). Four consecutive j share the
        // row's leading chunks: those are summed for the four at once
        // (four independent chains instead of one), each dot then goes on
        // alone over its last chunks and tail, which hold the entries of
        // row i just computed. Every dot is summed in the order `dot` sums
        // it: the same factor bit for bit.
        for i in 0..m {
            let j0 = i.saturating_sub(w);
            let (above, row) = l.split_at_mut(i * s);
            let row_i = &mut row[..s];
            // Row i's slot of column c ≥ j0 is c + w − i.
            let lead = j0 + w - i;
            // L_ij from its dot, of which the first `done` chunks are
            // summed in `acc`.
            let entry = |row_i: &mut [Real], j: usize, acc: f64x4, done: usize| {
                let x = &row_i[lead..j + w - i];
                let y = &above[j * s + j0 + w - j..j * s + w];
                let d = dot_from(acc, done, x, y);
                row_i[j + w - i] = (row_i[j + w - i] - d) * inv[j];
            };
            let mut j = j0;
            while j + 4 <= i {
                let n4 = 4 * ((j - j0) / 4);
                let b = |k: usize| &above[(j + k) * s + j0 + w - (j + k)..][..n4];
                let (b0, b1, b2, b3) = (b(0), b(1), b(2), b(3));
                let mut acc = [f64x4::ZERO; 4];
                let chunks = row_i[lead..lead + n4]
                    .chunks_exact(4)
                    .zip(b0.chunks_exact(4))
                    .zip(b1.chunks_exact(4))
                    .zip(b2.chunks_exact(4))
                    .zip(b3.chunks_exact(4));
                for ((((x, y0), y1), y2), y3) in chunks {
                    let xv = load4(x);
                    acc[0] = xv.mul_add(load4(y0), acc[0]);
                    acc[1] = xv.mul_add(load4(y1), acc[1]);
                    acc[2] = xv.mul_add(load4(y2), acc[2]);
                    acc[3] = xv.mul_add(load4(y3), acc[3]);
                }
                for (k, a) in acc.into_iter().enumerate() {
                    entry(row_i, j + k, a, n4 / 4);
                }
                j += 4;
            }
            for jk in j..i {
                entry(row_i, jk, f64x4::ZERO, 0);
            }
            let acc = row_i[w] - dot(&row_i[lead..w], &row_i[lead..w]);
            if !(acc > 0.0 && acc.is_finite()) {
                return None;
            }
            row_i[w] = acc.sqrt();
            inv[i] = 1.0 / row_i[w];
        }
        // Y = L⁻¹ B, a column at a time (column-major).
        let mut y = vec![0.0; m * n];
        for i in 0..m {
            for c in 0..n {
                y[c * m + i] = self.border[i * n + c];
            }
        }
        for c in 0..n {
            forward(&l, m, w, &mut y[c * m..(c + 1) * m]);
        }
        // S = C − Yᵀ Y.
        let mut sm = DMatrix::<Real>::zeros(n, n);
        for r in 0..n {
            for c in 0..=r {
                let mut v = self.corner[r * n + c];
                if r == c {
                    v += lm * v.max(1e-12);
                }
                v -= dot(&y[r * m..(r + 1) * m], &y[c * m..(c + 1) * m]);
                sm[(r, c)] = v;
                sm[(c, r)] = v;
            }
        }
        let schur = Cholesky::new(sm)?;
        Some(BorderedFactor {
            m,
            n,
            w,
            band: l,
            y,
            schur,
        })
    }
}

impl BorderedFactor {
    /// The solution (x_A, x_C) of H x = (g_A, g_C).
    pub fn solve(&self, ga: &[Real], gc: &[Real]) -> (Vec<Real>, Vec<Real>) {
        let (m, n) = (self.m, self.n);
        debug_assert!(ga.len() == m && gc.len() == n);
        let mut u = ga.to_vec();
        forward(&self.band, m, self.w, &mut u);
        let z = DVector::from_iterator(
            n,
            (0..n).map(|c| gc[c] - dot(&self.y[c * m..(c + 1) * m], &u)),
        );
        let xc = self.schur.solve(&z);
        for c in 0..n {
            let col = &self.y[c * m..(c + 1) * m];
            for (ui, yi) in u.iter_mut().zip(col) {
                *ui -= yi * xc[c];
            }
        }
        backward(&self.band, m, self.w, &mut u);
        (u, xc.iter().copied().collect())
    }

    /// uᵀ H⁻¹ u for u = (u_A, u_C): ‖L⁻¹ u‖² with H = L Lᵀ by blocks,
    /// ‖L_A⁻¹ u_A‖² + ‖L_S⁻¹ (u_C − Yᵀ L_A⁻¹ u_A)‖². `ua` is overwritten.
    pub fn inverse_quadratic(&self, ua: &mut [Real], uc: &[Real]) -> Real {
        let (m, n) = (self.m, self.n);
        debug_assert!(ua.len() == m && uc.len() == n);
        // L⁻¹ u is zero above u's first non-zero entry.
        let start = ua.iter().position(|&u| u != 0.0).unwrap_or(m);
        forward_from(&self.band, m, self.w, ua, start);
        let z = DVector::from_iterator(
            n,
            (0..n).map(|c| uc[c] - dot(&self.y[c * m..(c + 1) * m], ua)),
        );
        let zs = self
            .schur
            .l_dirty()
            .solve_lower_triangular(&z)
            .map_or(Real::INFINITY, |v| v.norm_squared());
        dot(ua, ua) + zs
    }

    /// The border block of H⁻¹: S⁻¹.
    pub fn border_inverse(&self) -> DMatrix<Real> {
        self.schur.inverse()
    }
}

/// The first four entries of `s`.
#[inline]
fn load4(s: &[Real]) -> f64x4 {
    f64x4::from([s[0], s[1], s[2], s[3]])
}

/// Σ a_k b_k over the common length, in four interleaved partial sums
/// (four wide; the order is fixed, so the result is deterministic).
#[inline]
fn dot(a: &[Real], b: &[Real]) -> Real {
    dot_from(f64x4::ZERO, 0, a, b)
}

/// [`dot`] with its first `done` chunks of four already summed into
/// `acc`: the same sums in the same order.
#[inline]
fn dot_from(mut acc: f64x4, done: usize, a: &[Real], b: &[Real]) -> Real {
    let n = a.len().min(b.len());
    let (a, b) = (&a[4 * done..n], &b[4 * done..n]);
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc = load4(x).mul_add(load4(y), acc);
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    let acc = acc.to_array();
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// v ← L⁻¹ v for the banded lower factor `l`.
fn forward(l: &[Real], m: usize, w: usize, v: &mut [Real]) {
    forward_from(l, m, w, v, 0);
}

/// [`forward`] of a `v` whose first `start` entries are zero (so are
/// the solution's).
fn forward_from(l: &[Real], m: usize, w: usize, v: &mut [Real], start: usize) {
    let s = w + 1;
    for i in start..m {
        let k0 = i.saturating_sub(w);
        let row = &l[i * s..(i + 1) * s];
        let acc = v[i] - dot(&row[k0 + w - i..w], &v[k0..i]);
        v[i] = acc / row[w];
    }
}

/// v ← L⁻ᵀ v for the banded lower factor `l`.
fn backward(l: &[Real], m: usize, w: usize, v: &mut [Real]) {
    let s = w + 1;
    for i in (0..m).rev() {
        let row = &l[i * s..(i + 1) * s];
        let xi = v[i] / row[w];
        v[i] = xi;
        let k0 = i.saturating_sub(w);
        for (vk, lk) in v[k0..i].iter_mut().zip(&row[k0 + w - i..w]) {
            *vk -= lk * xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::rng::{Stream, stream_rng};
    use rand::RngExt;

    /// A random bordered SPD system: Jᵀ J + I for a J whose rows touch
    /// at most w + 1 consecutive band unknowns and every border unknown.
    fn random(m: usize, n: usize, w: usize, seed: u64) -> Bordered {
        let mut rng = stream_rng(seed, 0, Stream::Detector);
        let mut h = Bordered::zeros(m, n, w);
        for i in 0..m {
            h.add_band(i, i, 1.0);
        }
        for r in 0..n {
            h.add_corner(r, r, 1.0);
        }
        for _ in 0..(3 * (m + n)) {
            let start = if m > 0 { rng.random_range(0..m) } else { 0 };
            let band: Vec<(usize, Real)> = (start..(start + w + 1).min(m))
                .map(|i| (i, rng.random_range(-1.0..1.0)))
                .collect();
            let bord: Vec<Real> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            for (a, &(i, vi)) in band.iter().enumerate() {
                for &(j, vj) in &band[..=a] {
                    h.add_band(i, j, vi * vj);
                }
                for (c, vc) in bord.iter().enumerate() {
                    h.add_border(i, c, vi * vc);
                }
            }
            for r in 0..n {
                for c in 0..=r {
                    h.add_corner(r, c, bord[r] * bord[c]);
                }
            }
        }
        h
    }

    #[test]
    fn a_two_by_two_band_with_a_border_by_hand() {
        // H = [[4, 2, 2], [2, 5, 1], [2, 1, 6]], A the leading 2 × 2, w = 1.
        // L of A: [[2, 0], [1, 2]]; Y = L⁻¹ [2, 1]ᵀ = [1, 0]ᵀ; S = 6 − 1 = 5.
        // H (1, 1, 1)ᵀ = (8, 8, 9)ᵀ.
        let mut h = Bordered::zeros(2, 1, 1);
        h.add_band(0, 0, 4.0);
        h.add_band(1, 0, 2.0);
        h.add_band(1, 1, 5.0);
        h.add_border(0, 0, 2.0);
        h.add_border(1, 0, 1.0);
        h.add_corner(0, 0, 6.0);
        let f = h.factor(0.0).unwrap();
        assert_eq!(f.band, vec![0.0, 2.0, 1.0, 2.0]);
        assert_eq!(f.y, vec![1.0, 0.0]);
        let (xa, xc) = f.solve(&[8.0, 8.0], &[9.0]);
        for v in xa.iter().chain(&xc) {
            assert!((v - 1.0).abs() < 1e-12, "{xa:?} {xc:?}");
        }
        // S⁻¹ = 1/5.
        assert!((f.border_inverse()[(0, 0)] - 0.2).abs() < 1e-15);
    }

    #[test]
    fn a_forward_solve_from_the_first_non_zero_is_the_full_one() {
        let h = random(50, 3, 9, 6);
        let f = h.factor(0.0).unwrap();
        let mut full: Vec<Real> = (0..50)
            .map(|i| if i < 17 { 0.0 } else { (i as Real).cos() })
            .collect();
        let mut from = full.clone();
        forward(&f.band, 50, f.w, &mut full);
        forward_from(&f.band, 50, f.w, &mut from, 17);
        assert_eq!(full, from);
        assert!(full[..17].iter().all(|&v| v == 0.0));
        // And uᵀH⁻¹u, which starts there, against the dense inverse.
        let u: Vec<Real> = (0..53)
            .map(|i| if i < 17 { 0.0 } else { (i as Real * 0.3).sin() })
            .collect();
        let dense = h.to_dense().cholesky().unwrap().inverse();
        let want = (0..53)
            .map(|i| (0..53).map(|j| u[i] * dense[(i, j)] * u[j]).sum::<Real>())
            .sum::<Real>();
        let mut ua = u[..50].to_vec();
        let got = f.inverse_quadratic(&mut ua, &u[50..]);
        assert!((got - want).abs() <= 1e-9 * want.abs(), "{got} vs {want}");
    }

    /// The band's factor one dot product at a time (the factorisation
    /// before its four-at-a-time rows).
    fn band_one_at_a_time(h: &Bordered, lm: Real) -> Vec<Real> {
        let (m, w) = (h.m, h.w);
        let s = w + 1;
        let mut l = h.damped_band(lm);
        let mut inv = vec![0.0; m];
        for i in 0..m {
            let j0 = i.saturating_sub(w);
            for j in j0..=i {
                let (above, row) = l.split_at_mut(i * s);
                let row_i = &mut row[..s];
                let a = &row_i[j0 + w - i..j + w - i];
                let acc = if j < i {
                    row_i[j + w - i] - dot(a, &above[j * s + j0 + w - j..j * s + w])
                } else {
                    row_i[w] - dot(a, a)
                };
                if j < i {
                    row_i[j + w - i] = acc * inv[j];
                } else {
                    row_i[w] = acc.sqrt();
                    inv[i] = 1.0 / row_i[w];
                }
            }
        }
        l
    }

    #[test]
    fn the_band_is_factorised_as_one_dot_at_a_time_bit_for_bit() {
        for (m, n, w, seed) in [
            (40, 4, 7, 1),
            (60, 1, 12, 5),
            (400, 3, 150, 7),
            (9, 0, 3, 8),
        ] {
            let h = random(m, n, w, seed);
            for lm in [0.0, 1e-3] {
                let f = h.factor(lm).unwrap();
                let want = band_one_at_a_time(&h, lm);
                let bits = |v: &[Real]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&f.band), bits(&want), "m {m} w {w} lm {lm}");
            }
        }
    }

    #[test]
    fn solves_and_inverts_as_the_dense_cholesky() {
        for (m, n, w, seed) in [
            (40, 4, 7, 1),
            (1, 2, 0, 2),
            (30, 0, 29, 3),
            (0, 3, 0, 4),
            (60, 1, 12, 5),
        ] {
            let h = random(m, n, w, seed);
            let dense = h.to_dense();
            let g: Vec<Real> = (0..m + n).map(|i| (i as Real * 0.37).sin()).collect();
            for lm in [0.0, 1e-3, 10.0] {
                let mut d = dense.clone();
                for i in 0..m + n {
                    d[(i, i)] += lm * dense[(i, i)].max(1e-12);
                }
                let ch = d.clone().cholesky().unwrap();
                let want = ch.solve(&DVector::from_column_slice(&g));
                let f = h.factor(lm).unwrap();
                let (xa, xc) = f.solve(&g[..m], &g[m..]);
                for (i, v) in xa.iter().chain(&xc).enumerate() {
                    assert!(
                        (v - want[i]).abs() <= 1e-10 * (1.0 + want[i].abs()),
                        "m {m} n {n} w {w} lm {lm}: x[{i}] {v} against {}",
                        want[i]
                    );
                }
                let inv = ch.inverse();
                let bi = f.border_inverse();
                for r in 0..n {
                    for c in 0..n {
                        let want = inv[(m + r, m + c)];
                        assert!((bi[(r, c)] - want).abs() <= 1e-10 * (1.0 + want.abs()));
                    }
                }
            }
        }
    }

    #[test]
    fn an_indefinite_matrix_is_refused() {
        let mut h = Bordered::zeros(2, 1, 1);
        h.add_band(0, 0, 1.0);
        h.add_band(1, 0, 2.0);
        h.add_band(1, 1, 1.0);
        h.add_corner(0, 0, 1.0);
        assert!(h.factor(0.0).is_none());
        let mut h = Bordered::zeros(1, 1, 0);
        h.add_band(0, 0, 1.0);
        h.add_border(0, 0, 2.0);
        h.add_corner(0, 0, 1.0);
        assert!(h.factor(0.0).is_none());
    }
}
