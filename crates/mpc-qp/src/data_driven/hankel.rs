//! Block-Hankel matrices of a signal and the numerical rank used by the
//! persistency-of-excitation check.

use nalgebra::DMatrix;

use crate::error::MpcError;

/// The block-Hankel matrix of depth `depth` with `cols` columns of the signal
/// `w` (d × T, column k = w_k), starting at sample `start`:
///
/// ```text
/// H[:, j] = (w_{start+j}, w_{start+j+1}, …, w_{start+j+depth−1})   (d·depth entries)
/// ```
///
/// Errors when the samples `start..start+depth+cols−1` are not all in `w`.
pub fn block_hankel(
    w: &DMatrix<f64>,
    start: usize,
    depth: usize,
    cols: usize,
) -> Result<DMatrix<f64>, MpcError> {
    let d = w.nrows();
    let last = start + depth + cols;
    if depth == 0 || cols == 0 || last - 1 > w.ncols() {
        return Err(MpcError::Invalid {
            key: "hankel".into(),
            reason: format!(
                "depth {depth} and {cols} columns from sample {start} need samples 0..={}, the signal has {} samples",
                last.saturating_sub(2),
                w.ncols()
            ),
        });
    }
    let mut h = DMatrix::zeros(d * depth, cols);
    for j in 0..cols {
        for i in 0..depth {
            h.view_mut((i * d, j), (d, 1))
                .copy_from(&w.column(start + j + i));
        }
    }
    Ok(h)
}

/// The numerical rank of a matrix and the tolerance it was measured with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankInfo {
    /// Number of singular values above `tolerance`.
    pub rank: usize,
    /// max(rows, cols)·ε·σ_max (the rule of LAPACK-based `rank` functions).
    pub tolerance: f64,
    /// Largest singular value.
    pub sigma_max: f64,
    /// Smallest singular value counted in the rank (0 for rank 0).
    pub sigma_min_kept: f64,
}

/// The numerical rank of `a`: the number of singular values above
/// max(rows, cols)·ε·σ_max.
pub fn numerical_rank(a: &DMatrix<f64>) -> RankInfo {
    if a.is_empty() {
        return RankInfo {
            rank: 0,
            tolerance: 0.0,
            sigma_max: 0.0,
            sigma_min_kept: 0.0,
        };
    }
    let sv = a.singular_values();
    let sigma_max = sv.iter().cloned().fold(0.0, f64::max);
    let tolerance = a.nrows().max(a.ncols()) as f64 * f64::EPSILON * sigma_max;
    let kept: Vec<f64> = sv.iter().cloned().filter(|&s| s > tolerance).collect();
    RankInfo {
        rank: kept.len(),
        tolerance,
        sigma_max,
        sigma_min_kept: kept
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min)
            .min(sigma_max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hankel_layout() {
        // w_k = (k, 10k)
        let w = DMatrix::from_fn(2, 6, |i, k| if i == 0 { k as f64 } else { 10.0 * k as f64 });
        let h = block_hankel(&w, 1, 3, 2).unwrap();
        assert_eq!(h.shape(), (6, 2));
        assert_eq!(h.column(0).as_slice(), &[1.0, 10.0, 2.0, 20.0, 3.0, 30.0]);
        assert_eq!(h.column(1).as_slice(), &[2.0, 20.0, 3.0, 30.0, 4.0, 40.0]);
        assert!(block_hankel(&w, 1, 3, 4).is_err());
        assert!(block_hankel(&w, 0, 3, 4).is_ok());
    }

    #[test]
    fn rank_of_a_rank_one_matrix() {
        let a = DMatrix::from_fn(4, 9, |i, j| (i + 1) as f64 * (j as f64 - 3.0));
        assert_eq!(numerical_rank(&a).rank, 1);
        assert_eq!(numerical_rank(&DMatrix::identity(3, 3)).rank, 3);
    }
}
