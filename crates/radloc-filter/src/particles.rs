//! The particle set, stored for the hot loops: one contiguous array per
//! field, sources in `r_max` slots laid out slot-major (`slot * n + i`), so
//! that the expected rate of every particle at one position is a loop over
//! contiguous memory that the compiler vectorises. A particle with r sources
//! uses slots 0..r; the unused slots hold intensity 0 and contribute nothing.

use radloc_core::math::{Point, Real};
use radloc_core::physics::Source;

/// N particles θ = (r, λ_B, x_1, y_1, λ_1, ..., x_r, y_r, λ_r).
#[derive(Debug, Clone)]
pub struct ParticleSet {
    n: usize,
    r_max: usize,
    /// Source count of each particle.
    pub(crate) r: Vec<u32>,
    /// Background λ_B (cps).
    pub(crate) bg: Vec<Real>,
    /// Source x, slot-major.
    pub(crate) sx: Vec<Real>,
    /// Source y, slot-major.
    pub(crate) sy: Vec<Real>,
    /// Source intensity at 1 m (cps), slot-major; 0 in unused slots.
    pub(crate) sl: Vec<Real>,
    /// When the particles are ordered by decreasing source count:
    /// `active[j]` = number of particles with more than j sources, so slot
    /// j of the rate loop visits only particles 0..active[j].
    active: Option<Vec<usize>>,
}

impl ParticleSet {
    /// An empty set (all r = 0, background 0) of `n` particles.
    pub fn zeros(n: usize, r_max: usize) -> Self {
        Self {
            n,
            r_max,
            r: vec![0; n],
            bg: vec![0.0; n],
            sx: vec![0.0; n * r_max],
            sy: vec![0.0; n * r_max],
            sl: vec![0.0; n * r_max],
            active: None,
        }
    }

    /// Reorders the particles by decreasing source count (a stable counting
    /// sort), so that the rate loop skips empty slots. Only valid while all
    /// weights are equal (after the prior or a resampling): the caller
    /// must not hold per-particle data in the old order.
    pub fn sort_by_count(&mut self) {
        self.sort_by_count_into(&mut Self::zeros(0, self.r_max));
    }

    /// [`Self::sort_by_count`] with a spare set whose buffers are reused
    /// (it receives the old order).
    pub fn sort_by_count_into(&mut self, spare: &mut Self) {
        let order = self.count_order();
        self.sort_by_count_with(&order, spare);
    }

    /// The order [`Self::sort_by_count`] puts the particles in: `order[k]`
    /// is the particle that goes to position k.
    pub fn count_order(&self) -> Vec<usize> {
        let n = self.n;
        let mut buckets = vec![0usize; self.r_max + 2];
        for &r in &self.r {
            buckets[self.r_max - r as usize + 1] += 1;
        }
        for k in 1..buckets.len() {
            buckets[k] += buckets[k - 1];
        }
        let mut order = vec![0usize; n];
        for (i, &r) in self.r.iter().enumerate() {
            let b = self.r_max - r as usize;
            order[buckets[b]] = i;
            buckets[b] += 1;
        }
        order
    }

    /// Puts the particles in the order [`Self::count_order`] gave (the
    /// spare set receives the old order).
    pub fn sort_by_count_with(&mut self, order: &[usize], spare: &mut Self) {
        self.gather_into(order, spare);
        let mut active = vec![0usize; self.r_max];
        for (j, a) in active.iter_mut().enumerate() {
            *a = spare.r.iter().take_while(|&&r| r as usize > j).count();
        }
        spare.active = Some(active);
        std::mem::swap(self, spare);
    }

    /// Number of particles the rate loop visits in slot `j`.
    #[inline]
    pub(crate) fn slot_len(&self, j: usize) -> usize {
        match &self.active {
            Some(a) => a[j],
            None => self.n,
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    pub fn r_max(&self) -> usize {
        self.r_max
    }

    /// Source count of particle `i`.
    #[inline]
    pub fn count(&self, i: usize) -> usize {
        self.r[i] as usize
    }

    /// Source counts of all particles.
    pub fn counts(&self) -> &[u32] {
        &self.r
    }

    /// Background of particle `i` (cps).
    #[inline]
    pub fn background(&self, i: usize) -> Real {
        self.bg[i]
    }

    /// All backgrounds.
    pub fn backgrounds(&self) -> &[Real] {
        &self.bg
    }

    #[inline]
    fn idx(&self, i: usize, j: usize) -> usize {
        j * self.n + i
    }

    /// Source `j` of particle `i`.
    #[inline]
    pub fn source(&self, i: usize, j: usize) -> Source {
        let k = self.idx(i, j);
        Source {
            x: self.sx[k],
            y: self.sy[k],
            intensity: self.sl[k],
        }
    }

    /// Sources of particle `i`.
    pub fn sources(&self, i: usize) -> Vec<Source> {
        (0..self.count(i)).map(|j| self.source(i, j)).collect()
    }

    /// Replaces particle `i` by the given background and sources (at most r_max).
    pub fn set_particle(&mut self, i: usize, background: Real, sources: &[Source]) {
        assert!(sources.len() <= self.r_max, "more sources than r_max");
        self.active = None;
        self.bg[i] = background;
        self.r[i] = sources.len() as u32;
        for j in 0..self.r_max {
            let k = self.idx(i, j);
            match sources.get(j) {
                Some(s) => {
                    self.sx[k] = s.x;
                    self.sy[k] = s.y;
                    self.sl[k] = s.intensity;
                }
                None => {
                    self.sx[k] = 0.0;
                    self.sy[k] = 0.0;
                    self.sl[k] = 0.0;
                }
            }
        }
    }

    /// Makes particle `i` a copy of particle `k` of `other` (same r_max).
    pub(crate) fn copy_particle_from(&mut self, i: usize, other: &Self, k: usize) {
        debug_assert_eq!(self.r_max, other.r_max);
        self.active = None;
        self.r[i] = other.r[k];
        self.bg[i] = other.bg[k];
        for j in 0..self.r_max {
            let (a, b) = (self.idx(i, j), other.idx(k, j));
            self.sx[a] = other.sx[b];
            self.sy[a] = other.sy[b];
            self.sl[a] = other.sl[b];
        }
    }

    #[inline]
    pub(crate) fn set_source(&mut self, i: usize, j: usize, s: Source) {
        let k = self.idx(i, j);
        self.sx[k] = s.x;
        self.sy[k] = s.y;
        self.sl[k] = s.intensity;
    }

    /// Appends a source to particle `i` (caller checks r < r_max).
    pub(crate) fn push_source(&mut self, i: usize, s: Source) {
        self.active = None;
        let j = self.count(i);
        debug_assert!(j < self.r_max);
        self.set_source(i, j, s);
        self.r[i] += 1;
    }

    /// Removes source `j` of particle `i` (the last source takes its slot).
    pub(crate) fn remove_source(&mut self, i: usize, j: usize) {
        self.active = None;
        let last = self.count(i) - 1;
        if j != last {
            let s = self.source(i, last);
            self.set_source(i, j, s);
        }
        self.set_source(
            i,
            last,
            Source {
                x: 0.0,
                y: 0.0,
                intensity: 0.0,
            },
        );
        self.r[i] -= 1;
    }

    /// Largest source count in the set: the slots the rate loop must visit.
    pub fn max_count(&self) -> usize {
        match &self.active {
            Some(a) => a.iter().take_while(|&&m| m > 0).count(),
            None => self.r.iter().copied().max().unwrap_or(0) as usize,
        }
    }

    /// Expected true rate λ (eq. 6) of every particle at `p`, into `out`
    /// (length N). `slots` is the number of source slots to visit (use
    /// [`Self::max_count`]).
    pub fn true_rates_at(&self, p: Point, height: Real, slots: usize, out: &mut [Real]) {
        let n = self.n;
        assert_eq!(out.len(), n);
        out.copy_from_slice(&self.bg);
        let d2 = height * height;
        for j in 0..slots {
            let m = self.slot_len(j);
            let xs = &self.sx[j * n..j * n + m];
            let ys = &self.sy[j * n..j * n + m];
            let ls = &self.sl[j * n..j * n + m];
            for (((o, &x), &y), &l) in out[..m].iter_mut().zip(xs).zip(ys).zip(ls) {
                let dx = x - p.x;
                let dy = y - p.y;
                *o += l / (dx * dx + dy * dy + d2);
            }
        }
    }

    /// [`Self::true_rates_at`] for the particles `start..start + out.len()`.
    pub fn true_rates_range_at(
        &self,
        p: Point,
        height: Real,
        slots: usize,
        start: usize,
        out: &mut [Real],
    ) {
        let n = self.n;
        let end = start + out.len();
        assert!(end <= n);
        out.copy_from_slice(&self.bg[start..end]);
        let d2 = height * height;
        for j in 0..slots {
            let m = self.slot_len(j).clamp(start, end);
            let range = j * n + start..j * n + m;
            let (xs, ys, ls) = (
                &self.sx[range.clone()],
                &self.sy[range.clone()],
                &self.sl[range],
            );
            for (((o, &x), &y), &l) in out[..m - start].iter_mut().zip(xs).zip(ys).zip(ls) {
                let dx = x - p.x;
                let dy = y - p.y;
                *o += l / (dx * dx + dy * dy + d2);
            }
        }
    }

    /// Expected detected rate λ' = λ·exp(−τλ) (eq. 7) of every particle at
    /// `p`, floored at [`RATE_FLOOR`](radloc_core::physics::RATE_FLOOR).
    pub fn detected_rates_at(&self, p: Point, height: Real, tau: Real, out: &mut [Real]) {
        self.true_rates_at(p, height, self.max_count(), out);
        crate::simd::dead_time_in_place(out, tau);
    }

    /// Copies the particles `idx` (in order) into a new set: the gather of
    /// resampling.
    pub fn gather(&self, idx: &[usize]) -> Self {
        let mut out = Self::zeros(idx.len(), self.r_max);
        self.gather_into(idx, &mut out);
        out
    }

    /// [`Self::gather`] into `out`, reusing its buffers. Only the slots a
    /// particle uses are copied; the others get intensity 0.
    pub fn gather_into(&self, idx: &[usize], out: &mut Self) {
        let m = idx.len();
        let size = m * self.r_max;
        out.n = m;
        out.r_max = self.r_max;
        out.active = None;
        out.r.resize(m, 0);
        out.bg.resize(m, 0.0);
        out.sx.resize(size, 0.0);
        out.sy.resize(size, 0.0);
        out.sl.resize(size, 0.0);
        for (k, &i) in idx.iter().enumerate() {
            out.r[k] = self.r[i];
            out.bg[k] = self.bg[i];
        }
        for j in 0..self.r_max {
            for (k, &i) in idx.iter().enumerate() {
                let a = j * m + k;
                if (self.r[i] as usize) > j {
                    let b = j * self.n + i;
                    out.sx[a] = self.sx[b];
                    out.sy[a] = self.sy[b];
                    out.sl[a] = self.sl[b];
                } else {
                    out.sl[a] = 0.0;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_by_hand_with_mixed_counts() {
        let mut ps = ParticleSet::zeros(3, 4);
        ps.set_particle(0, 500.0, &[]);
        ps.set_particle(
            1,
            400.0,
            &[Source {
                x: 3.0,
                y: 4.0,
                intensity: 1000.0,
            }],
        );
        ps.set_particle(
            2,
            300.0,
            &[
                Source {
                    x: 0.0,
                    y: 0.0,
                    intensity: 100.0,
                },
                Source {
                    x: 1.0,
                    y: 0.0,
                    intensity: 125.0,
                },
            ],
        );
        let mut out = vec![0.0; 3];
        ps.true_rates_at(Point::new(0.0, 0.0), 0.5, ps.max_count(), &mut out);
        assert_eq!(out[0], 500.0);
        assert!((out[1] - (400.0 + 1000.0 / 25.25)).abs() < 1e-12);
        // 300 + 100/0.25 + 125/1.25 = 300 + 400 + 100
        assert!((out[2] - 800.0).abs() < 1e-12);
        ps.detected_rates_at(Point::new(0.0, 0.0), 0.5, 2e-5, &mut out);
        assert!((out[2] - 800.0 * (-0.016f64).exp()).abs() < 1e-9);
    }

    #[test]
    fn sorting_by_count_keeps_rates() {
        let mut ps = ParticleSet::zeros(5, 3);
        let s = |x: f64| Source {
            x,
            y: 1.0,
            intensity: 100.0 * x,
        };
        ps.set_particle(0, 10.0, &[s(1.0)]);
        ps.set_particle(1, 20.0, &[]);
        ps.set_particle(2, 30.0, &[s(1.0), s(2.0), s(3.0)]);
        ps.set_particle(3, 40.0, &[s(2.0), s(1.0)]);
        ps.set_particle(4, 50.0, &[s(3.0)]);
        let mut before = vec![0.0; 5];
        ps.true_rates_at(Point::new(0.0, 0.0), 0.5, ps.max_count(), &mut before);
        ps.sort_by_count();
        assert_eq!(ps.counts(), &[3, 2, 1, 1, 0]);
        assert_eq!(
            ps.backgrounds(),
            &[30.0, 40.0, 10.0, 50.0, 20.0],
            "stable within a count"
        );
        assert_eq!(ps.max_count(), 3);
        let mut after = vec![0.0; 5];
        ps.true_rates_at(Point::new(0.0, 0.0), 0.5, ps.max_count(), &mut after);
        let perm = [2, 3, 0, 4, 1];
        for k in 0..5 {
            assert!((after[k] - before[perm[k]]).abs() < 1e-12);
        }
    }

    #[test]
    fn remove_and_push_keep_slots_consistent() {
        let mut ps = ParticleSet::zeros(2, 3);
        let s = |x| Source {
            x,
            y: 0.0,
            intensity: 1.0,
        };
        ps.set_particle(1, 1.0, &[s(1.0), s(2.0), s(3.0)]);
        ps.remove_source(1, 0);
        assert_eq!(ps.count(1), 2);
        assert_eq!(ps.source(1, 0).x, 3.0);
        assert_eq!(ps.source(1, 2).intensity, 0.0);
        ps.push_source(1, s(9.0));
        assert_eq!(ps.source(1, 2).x, 9.0);
        let g = ps.gather(&[1, 1, 0]);
        assert_eq!(g.count(0), 3);
        assert_eq!(g.count(2), 0);
        assert_eq!(g.source(1, 2).x, 9.0);
    }
}
