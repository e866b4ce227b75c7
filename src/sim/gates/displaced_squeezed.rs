//! DisplacedSqueezed(r_d, phi_d, r_s, phi_s): the exact Fock amplitudes of `D(alpha) S(z)|0>`.
//!
//! SF 0.23 conventions: `alpha = r_d e^{i phi_d}`, `z = r_s e^{i phi_s}`,
//! `S(z) = exp((z^* a^2 - z a^+2) / 2)`. With `t = e^{i phi_s} tanh r_s` the state is
//! annihilated by `D S a S^+ D^+ ∝ (a - alpha) + t (a^+ - alpha^*)` (Yuen 1976; Gerry &
//! Knight, ch. 7), so its amplitudes `c_n = <n|D S|0>` obey
//!   `c_0 = exp(-|alpha|^2/2 - alpha^*2 t/2) / sqrt(cosh r_s)`,
//!   `sqrt(n+1) c_{n+1} = (alpha + t alpha^*) c_n - t sqrt(n) c_{n-1}`,
//! the three-term recurrence of the Hermite polynomials in SF's closed form
//! `c_n = c_0 (t/2)^{n/2} H_n(gamma / sqrt(e^{i phi_s} sinh 2 r_s)) / sqrt(n!)`,
//! `gamma = alpha cosh r_s + alpha^* e^{i phi_s} sinh r_s`, without its division by
//! `sqrt(sinh 2 r_s)` (no regulariser at small squeezing). Each amplitude is exact, so the
//! truncated state is the exact state truncated once. Derivatives: the forward mode of the
//! same recurrence.

use super::def::{Ctx, Form, GateDef};
use super::{isq, sq, I, ZERO};
use num_complex::Complex64 as C;

/// `out[n] = <n|D(r_d e^{i phi_d}) S(r_s e^{i phi_s})|0>` for `n < out.len()`.
pub fn ket(r_d: f64, phi_d: f64, r_s: f64, phi_s: f64, out: &mut [C]) {
    let c = out.len();
    build([r_d, phi_d, r_s, phi_s], c, 1, out, None);
}

/// The amplitudes and their derivatives with respect to `(r_d, phi_d, r_s, phi_s)` as the
/// first columns of row-major `c x c` matrices: `u[n * c] = c_n`, `d[j c^2 + n c] =
/// dc_n/darg_j` (the executor's preparation on a vacuum mode; the other entries are left
/// alone).
pub fn column(args: [f64; 4], c: usize, u: &mut [C], d: Option<&mut [C]>) {
    assert_eq!(u.len(), c * c);
    build(args, c, c, u, d);
}

fn build(
    [r_d, phi_d, r_s, phi_s]: [f64; 4],
    c: usize,
    s: usize,
    out: &mut [C],
    d: Option<&mut [C]>,
) {
    if c == 0 {
        return;
    }
    let alpha = C::from_polar(r_d, phi_d);
    let ea = C::from_polar(1.0, phi_d);
    let es = C::from_polar(1.0, phi_s);
    let th = r_s.tanh();
    let t = es * th;
    let ac = alpha.conj();
    let beta = alpha + t * ac;
    out[0] = (-0.5 * r_d * r_d - 0.5 * ac * ac * t).exp() / r_s.cosh().sqrt();
    for n in 0..c - 1 {
        let prev = if n > 0 { out[(n - 1) * s] } else { ZERO };
        out[(n + 1) * s] = (beta * out[n * s] - t * sq(n) * prev) * isq(n + 1);
    }
    let Some(d) = d else {
        return;
    };
    let block = c * s;
    assert_eq!(d.len(), 4 * block);
    // d(alpha), d(t) and d(ln c_0) per argument.
    let sech2 = 1.0 - th * th;
    let dalpha = [ea, I * alpha, ZERO, ZERO];
    let dt = [ZERO, ZERO, es * sech2, I * t];
    for j in 0..4 {
        let (da, dtj) = (dalpha[j], dt[j]);
        let dac = da.conj();
        let dbeta = da + dtj * ac + t * dac;
        // ln c_0 = -alpha alpha^*/2 - alpha^*2 t/2 - ln(cosh r_s)/2.
        let mut dlog = -0.5 * (da * ac + alpha * dac) - ac * dac * t - 0.5 * ac * ac * dtj;
        if j == 2 {
            dlog -= 0.5 * th;
        }
        let dj = &mut d[j * block..(j + 1) * block];
        dj[0] = dlog * out[0];
        for n in 0..c - 1 {
            let (prev, dprev) = if n > 0 {
                (out[(n - 1) * s], dj[(n - 1) * s])
            } else {
                (ZERO, ZERO)
            };
            dj[(n + 1) * s] = (dbeta * out[n * s] + beta * dj[n * s]
                - (dtj * prev + t * dprev) * sq(n))
                * isq(n + 1);
        }
    }
}

/// On a vacuum mode only the first column is ever used; the others are zero.
fn build_def(a: &[f64], x: &Ctx, u: &mut [C], mut d: Option<&mut [C]>) {
    u.fill(ZERO);
    if let Some(d) = d.as_deref_mut() {
        d.fill(ZERO);
    }
    column([a[0], a[1], a[2], a[3]], x.c, u, d);
}

/// DisplacedSqueezed(r_d, phi_d, r_s, phi_s) on a vacuum mode: dense (its first column),
/// `r_d` and `r_s` active.
pub const DISPLACED_SQUEEZED: GateDef = GateDef {
    active: &[0, 2],
    preparation: true,
    ..GateDef::new("DisplacedSqueezed", Form::Dense, build_def)
};
