//! LossChannel(T): pure loss (energy transmissivity T), a channel on density matrices.
//!
//! Kraus operators `E_l = ((1-T)/T)^{l/2} a^l / sqrt(l!) T^{n/2}`, so on matrix elements
//! `N(rho)[m, m'] = sum_l c_l(m, m') rho[m+l, m'+l]` with
//! `c_l(m, m') = sqrt(C(m+l, l) C(m'+l, l)) (1-T)^l T^{(m+m')/2}` — lowering only, hence the
//! exact restriction to the cutoff. Its T-derivative is the derivative of these coefficients;
//! its adjoint (reverse pass) `N^*(G)[n, n'] = sum_l c_l(n-l, n'-l) G[n-l, n'-l]`.

/// log of the binomial coefficient C(n, k) via a running sum (n small).
fn ln_binom(n: usize, k: usize) -> f64 {
    (1..=k).map(|i| ((n - k + i) as f64 / i as f64).ln()).sum()
}

/// `x^e` with `0^0 = 1`.
fn powi0(x: f64, e: f64) -> f64 {
    if e == 0.0 {
        1.0
    } else {
        x.powf(e)
    }
}

/// `c_l(m, m')` and its T-derivative.
pub fn coef(t: f64, l: usize, m: usize, mp: usize) -> (f64, f64) {
    let b = (0.5 * (ln_binom(m + l, l) + ln_binom(mp + l, l))).exp();
    let s = 0.5 * (m + mp) as f64;
    let lf = l as f64;
    let a = powi0(1.0 - t, lf);
    let p = powi0(t, s);
    let da = if l == 0 {
        0.0
    } else {
        -lf * powi0(1.0 - t, lf - 1.0)
    };
    let dp = if s == 0.0 { 0.0 } else { s * powi0(t, s - 1.0) };
    (b * a * p, b * (da * p + a * dp))
}
