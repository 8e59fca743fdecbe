//! Low-variance (systematic) resampling: Thrun, Burgard & Fox,
//! *Probabilistic Robotics* (2005), Table 4.4; Hol, Schön & Gustafsson,
//! "On resampling algorithms for particle filters" (2006),
//! doi:10.1109/NSSPW.2006.4378824.

/// Indices of the particles kept by low-variance resampling of normalised
/// `weights`, with the single uniform draw `u` ∈ [0, 1/N): particle i is
/// picked for each pointer u + m/N, m = 0..N−1, walking the cumulative
/// weights once. The last index is guarded against round-off.
pub fn low_variance(weights: &[f64], u: f64) -> Vec<usize> {
    let n = weights.len();
    let mut out = Vec::with_capacity(n);
    if n == 0 {
        return out;
    }
    let step = 1.0 / n as f64;
    let mut c = weights[0];
    let mut i = 0;
    for m in 0..n {
        let target = u + m as f64 * step;
        while target > c && i < n - 1 {
            i += 1;
            c += weights[i];
        }
        out.push(i);
    }
    out
}

/// Effective sample size 1 / Σ w² of normalised weights.
pub fn effective_sample_size(weights: &[f64]) -> f64 {
    1.0 / weights.iter().map(|w| w * w).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_weight_vector() {
        // Cumulative 0.1, 0.4, 0.4, 1.0; pointers 0.05, 0.3, 0.55, 0.8.
        let w = [0.1, 0.3, 0.0, 0.6];
        assert_eq!(low_variance(&w, 0.05), vec![0, 1, 3, 3]);
        // Pointers 0.2, 0.45, 0.7, 0.95.
        assert_eq!(low_variance(&w, 0.2), vec![1, 3, 3, 3]);
        // Uniform weights give every particle once.
        assert_eq!(low_variance(&[0.25; 4], 0.1), vec![0, 1, 2, 3]);
    }

    #[test]
    fn round_off_is_guarded() {
        // Weights that sum to slightly less than one must not overrun.
        let w = [0.333_333_3; 3];
        let idx = low_variance(&w, 0.333_333_33 - 1e-12);
        assert_eq!(idx.len(), 3);
        assert!(idx.iter().all(|&i| i < 3));
        assert_eq!(*idx.last().unwrap(), 2);
    }

    #[test]
    fn ess_by_hand() {
        assert!((effective_sample_size(&[0.25; 4]) - 4.0).abs() < 1e-12);
        // 1 / (0.01 + 0.81) = 1.2195...
        assert!((effective_sample_size(&[0.1, 0.9]) - 1.0 / 0.82).abs() < 1e-12);
    }
}
