//! Closed forms for a single vertical rope of length L fixed at the top with a tip mass M:
//! the static elongation (paper, Fig. 3) and the axial natural frequencies, roots of
//! beta L tan(beta L) = rho L / M with omega = beta sqrt(EA / rho).

/// k-th root (k = 1, 2, ...) of x tan x = r, x in ((k-1) pi, (k-1) pi + pi/2), by bisection.
pub(crate) fn tip_mass_root(k: usize, r: f64) -> f64 {
    let base = (k.max(1) - 1) as f64 * std::f64::consts::PI;
    let (mut lo, mut hi) = (base + 1e-15, base + std::f64::consts::FRAC_PI_2 - 1e-15);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid * mid.tan() < r {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// k-th axial natural angular frequency of a fixed-top rope with tip mass, rad/s.
pub fn tip_mass_frequency_rad_s(
    k: usize,
    length_m: f64,
    rho_kg_m: f64,
    ea_n: f64,
    tip_mass_kg: f64,
) -> f64 {
    let x = tip_mass_root(k, rho_kg_m * length_m / tip_mass_kg);
    x / length_m * (ea_n / rho_kg_m).sqrt()
}

/// The weightless-spring estimate sqrt(EA / (L M)), rad/s.
pub(crate) fn massless_frequency_rad_s(length_m: f64, ea_n: f64, tip_mass_kg: f64) -> f64 {
    (ea_n / (length_m * tip_mass_kg)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn root_satisfies_its_equation_and_tends_to_the_massless_limit() {
        for r in [1e-3, 0.12, 1.0, 10.0] {
            for k in 1..4 {
                let x = tip_mass_root(k, r);
                assert!((x * x.tan() - r).abs() < 1e-9 * r.max(1.0), "r={r} k={k}");
            }
        }
        // light rope: omega -> sqrt(EA / (L M))
        let w = tip_mass_frequency_rad_s(1, 100.0, 1e-3, 1e8, 1e4);
        let w0 = massless_frequency_rad_s(100.0, 1e8, 1e4);
        assert!((w / w0 - 1.0).abs() < 1e-5);
    }
}
