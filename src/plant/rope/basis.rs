//! Galerkin shape functions on the normalised branch coordinate xi = x / l in [0, 1] and the
//! constant integral tables of the Lagrangian (see `docs/model.md`). Because every
//! length-dependence of the rope's kinetic, elastic and dissipation terms factors out as a
//! power of l, these tables are computed once at start-up by Gauss-Legendre quadrature.

use std::f64::consts::PI;

/// Most modes per branch.
pub(crate) const MAX_MODES: usize = 10;

/// Which family of shape functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BasisKind {
    /// The paper's X_k = sin((2k-1) pi xi / 2): zero strain at the cabin end.
    Sine,
    /// X_1 = xi (carries the cabin-end strain, exact static tip elongation), then
    /// X_k = sin((2k-3) pi xi / 2) for k >= 2.
    StaticCorrected,
}

impl BasisKind {
    /// Value, first and second derivative of shape function `k` (0-based) at `xi`.
    #[inline]
    pub(crate) fn eval(self, k: usize, xi: f64) -> (f64, f64, f64) {
        let (lin, idx) = match self {
            BasisKind::Sine => (false, k),
            BasisKind::StaticCorrected => (k == 0, k.wrapping_sub(1)),
        };
        if lin {
            return (xi, 1.0, 0.0);
        }
        let w = (2 * idx + 1) as f64 * PI / 2.0;
        let (s, c) = (w * xi).sin_cos();
        (s, w * c, -w * w * s)
    }
}

/// Square table of at most [`MAX_MODES`] entries a side.
pub(crate) type Table = [[f64; MAX_MODES]; MAX_MODES];
/// Vector of at most [`MAX_MODES`] entries.
pub(crate) type Vector = [f64; MAX_MODES];

/// The integrals (all over xi in [0, 1]); Y_k = (1 - xi) X_k'' - X_k'.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Tables {
    /// Modes per branch.
    pub(crate) n: usize,
    /// Basis family.
    pub(crate) kind: BasisKind,
    /// A_k = int (1-xi) X_k'.
    pub(crate) a: Vector,
    /// C_k = int X_k.
    pub(crate) c: Vector,
    /// e_k = X_k(1) (cabin end).
    pub(crate) e: Vector,
    /// X_k'(0) (wheel end strain).
    pub(crate) d0: Vector,
    /// Y_k(0).
    pub(crate) y0: Vector,
    /// B_jk = int (1-xi)^2 X_j' X_k'.
    pub(crate) b: Table,
    /// D_jk = int (1-xi) X_j' X_k.
    pub(crate) d: Table,
    /// N_jk = int X_j X_k.
    pub(crate) nn: Table,
    /// K_jk = int X_j' X_k'.
    pub(crate) k: Table,
    /// G_jk = int X_j' Y_k.
    pub(crate) g: Table,
    /// H_jk = int Y_j Y_k.
    pub(crate) h: Table,
    /// Largest generalised eigenvalue of (K, N): the stiffest mode's omega^2 l^2 / c^2.
    pub(crate) lambda_max: f64,
}

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton iteration on P_n).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        out.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    out
}

impl Tables {
    /// Build the tables for `n` modes (1..=MAX_MODES) of `kind`.
    pub(crate) fn new(kind: BasisKind, n: usize) -> Self {
        assert!(
            (1..=MAX_MODES).contains(&n),
            "modes out of range (validated upstream)"
        );
        let z = [0.0; MAX_MODES];
        let zz = [[0.0; MAX_MODES]; MAX_MODES];
        let mut t = Tables {
            n,
            kind,
            a: z,
            c: z,
            e: z,
            d0: z,
            y0: z,
            b: zz,
            d: zz,
            nn: zz,
            k: zz,
            g: zz,
            h: zz,
            lambda_max: 0.0,
        };
        // 48 sub-intervals x 12-point rule: exact to round-off for these trigonometric
        // polynomials up to mode 10 (frequency ~ 60 rad per unit xi).
        let rule = gauss_legendre(12);
        let panels = 48;
        for p in 0..panels {
            let (lo, hi) = (p as f64 / panels as f64, (p + 1) as f64 / panels as f64);
            for &(x, w) in &rule {
                let xi = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x;
                let wq = 0.5 * (hi - lo) * w;
                let mut f = [(0.0, 0.0, 0.0); MAX_MODES];
                let mut y = [0.0; MAX_MODES];
                for k in 0..n {
                    f[k] = kind.eval(k, xi);
                    y[k] = (1.0 - xi) * f[k].2 - f[k].1;
                }
                let om = 1.0 - xi;
                for j in 0..n {
                    t.a[j] += wq * om * f[j].1;
                    t.c[j] += wq * f[j].0;
                    for k in 0..n {
                        t.b[j][k] += wq * om * om * f[j].1 * f[k].1;
                        t.d[j][k] += wq * om * f[j].1 * f[k].0;
                        t.nn[j][k] += wq * f[j].0 * f[k].0;
                        t.k[j][k] += wq * f[j].1 * f[k].1;
                        t.g[j][k] += wq * f[j].1 * y[k];
                        t.h[j][k] += wq * y[j] * y[k];
                    }
                }
            }
        }
        for k in 0..n {
            let (x1, _, _) = kind.eval(k, 1.0);
            let (_, dx0, ddx0) = kind.eval(k, 0.0);
            t.e[k] = x1;
            t.d0[k] = dx0;
            t.y0[k] = ddx0 - dx0;
        }
        t.lambda_max = max_generalised_eigenvalue(&t.k, &t.nn, n);
        t
    }
}

/// Largest eigenvalue of K v = lambda N v (both symmetric, N positive definite).
pub(crate) fn max_generalised_eigenvalue(k: &Table, nn: &Table, n: usize) -> f64 {
    let km = nalgebra::DMatrix::from_fn(n, n, |i, j| k[i][j]);
    let nm = nalgebra::DMatrix::from_fn(n, n, |i, j| nn[i][j]);
    let l = nm
        .cholesky()
        .expect("mass table of a linearly independent basis is positive definite")
        .l();
    let linv = l
        .clone()
        .try_inverse()
        .expect("Cholesky factor is invertible");
    let s = &linv * km * linv.transpose();
    let s = 0.5 * (&s + s.transpose());
    nalgebra::SymmetricEigen::new(s)
        .eigenvalues
        .iter()
        .cloned()
        .fold(f64::MIN, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_tables_match_closed_forms() {
        let t = Tables::new(BasisKind::Sine, 3);
        for j in 0..3 {
            let w = (2 * j + 1) as f64 * PI / 2.0;
            assert!((t.nn[j][j] - 0.5).abs() < 1e-13);
            assert!((t.k[j][j] - 0.5 * w * w).abs() < 1e-11);
            assert!((t.c[j] - 1.0 / w).abs() < 1e-13);
            assert!((t.e[j] - if j % 2 == 0 { 1.0 } else { -1.0 }).abs() < 1e-15);
            for k in 0..3 {
                if j != k {
                    assert!(t.nn[j][k].abs() < 1e-13 && t.k[j][k].abs() < 1e-11);
                }
            }
        }
        let w3 = 5.0 * PI / 2.0;
        assert!((t.lambda_max - w3 * w3).abs() < 1e-8);
    }

    #[test]
    fn static_corrected_first_function_is_linear() {
        let t = Tables::new(BasisKind::StaticCorrected, 2);
        assert!((t.nn[0][0] - 1.0 / 3.0).abs() < 1e-13);
        assert!((t.k[0][0] - 1.0).abs() < 1e-13);
        assert!((t.c[0] - 0.5).abs() < 1e-13);
        assert!((t.a[0] - 0.5).abs() < 1e-13);
    }
}
