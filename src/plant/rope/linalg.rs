//! Allocation-free dense Cholesky on fixed-size tables (the hot path cannot use
//! nalgebra's heap-backed dynamic matrices).

use super::basis::{Table, Vector};

/// Factor the leading `n` x `n` block of `a` in place (lower triangle = L, A = L L^T).
/// Returns false if the matrix is not positive definite (a numerical fault upstream).
#[inline]
pub(crate) fn cholesky(a: &mut Table, n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    true
}

/// Solve L L^T x = b in place with a factor from [`cholesky`].
#[inline]
pub(crate) fn cholesky_solve(l: &Table, n: usize, b: &mut Vector) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * b[k];
        }
        b[i] = s / l[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k][i] * b[k];
        }
        b[i] = s / l[i][i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::rope::basis::MAX_MODES;

    #[test]
    fn solves_a_small_spd_system_and_rejects_an_indefinite_one() {
        let mut a = [[0.0; MAX_MODES]; MAX_MODES];
        a[0][0] = 4.0;
        a[0][1] = 2.0;
        a[1][0] = 2.0;
        a[1][1] = 3.0;
        let orig = a;
        assert!(cholesky(&mut a, 2));
        let mut b = [0.0; MAX_MODES];
        b[0] = 1.0;
        b[1] = 2.0;
        cholesky_solve(&a, 2, &mut b);
        let r0 = orig[0][0] * b[0] + orig[0][1] * b[1];
        let r1 = orig[1][0] * b[0] + orig[1][1] * b[1];
        assert!((r0 - 1.0).abs() < 1e-14 && (r1 - 2.0).abs() < 1e-14);
        let mut bad = orig;
        bad[1][1] = 0.5;
        assert!(!cholesky(&mut bad, 2));
    }
}
