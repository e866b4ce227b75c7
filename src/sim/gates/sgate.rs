//! Sgate(r, phi): single-mode squeezing.
//!
//! SF 0.23 convention: `S(z) = exp((z^* a^2 - z a^+^2) / 2)`, `z = r e^{i phi}`. Disentangled,
//! `S = exp(-tau a^+^2/2) sech(r)^(n+1/2) exp(tau^* a^2/2)`, `tau = e^{i phi} tanh r`, so with
//! generating function `sqrt(sech r) exp(-tau x^2/2 + tau^* y^2/2 + sech r x y)`:
//!   `S[0,0] = sqrt(sech r),  sqrt(m) S[m,0] = -tau sqrt(m-1) S[m-2,0]`,
//!   `sqrt(n) S[m,n] = tau^* sqrt(n-1) S[m,n-2] + sech r sqrt(m) S[m-1,n-1]`.
//! Elements with m + n odd vanish. d/dr: forward mode of the recurrence. d/dphi:
//! `S(r,phi) = R(phi/2) S(r,0) R(-phi/2)`, so `dS/dphi[m,n] = i (m - n)/2 S[m,n]`.

use super::def::{build_two, ClosedForm, Ctx, Form, GateDef};
use super::{sq, I, ZERO};
use num_complex::Complex64 as C;

/// Row-major `cutoff x cutoff` matrix of Sgate(r, phi).
pub fn matrix(r: f64, phi: f64, cutoff: usize, out: &mut [C]) {
    build(r, phi, cutoff, out, None);
}

/// U into `u`, dU/dr into `d_r`, dU/dphi into `d_phi`.
pub fn d_matrix(r: f64, phi: f64, cutoff: usize, u: &mut [C], d_r: &mut [C], d_phi: &mut [C]) {
    build(r, phi, cutoff, u, Some(d_r));
    assert_eq!(d_phi.len(), cutoff * cutoff);
    for m in 0..cutoff {
        for n in 0..cutoff {
            d_phi[m * cutoff + n] = I * (0.5 * (m as f64 - n as f64)) * u[m * cutoff + n];
        }
    }
}

fn build(r: f64, phi: f64, c: usize, out: &mut [C], mut dr: Option<&mut [C]>) {
    assert_eq!(out.len(), c * c);
    if c == 0 {
        return;
    }
    let e = C::from_polar(1.0, phi);
    let sc = 1.0 / r.cosh();
    let th = r.tanh();
    let r00 = -e * th; // coefficient of x^2 (output pairs)
    let r11 = e.conj() * th; // coefficient of y^2 (input pairs)
    let dr00 = -e * (sc * sc);
    let dr11 = e.conj() * (sc * sc);
    let dsc = -sc * th;
    out.fill(ZERO);
    let s0 = sc.sqrt();
    out[0] = C::new(s0, 0.0);
    if let Some(d) = dr.as_deref_mut() {
        assert_eq!(d.len(), c * c);
        d.fill(ZERO);
        d[0] = C::new(-0.5 * th * s0, 0.0);
    }
    for m in (2..c).step_by(2) {
        let f = sq(m - 1) / sq(m);
        let prev = out[(m - 2) * c];
        out[m * c] = r00 * prev * f;
        if let Some(d) = dr.as_deref_mut() {
            d[m * c] = (dr00 * prev + r00 * d[(m - 2) * c]) * f;
        }
    }
    for m in 0..c {
        for n in 1..c {
            if (m + n) % 2 == 1 {
                continue;
            }
            let inv = 1.0 / sq(n);
            let z2 = if n >= 2 { out[m * c + n - 2] } else { ZERO };
            let z1 = if m >= 1 {
                out[(m - 1) * c + n - 1]
            } else {
                ZERO
            };
            let f2 = if n >= 2 { sq(n - 1) * inv } else { 0.0 };
            let f1 = sq(m) * inv;
            out[m * c + n] = r11 * z2 * f2 + z1 * (sc * f1);
            if let Some(d) = dr.as_deref_mut() {
                let d2 = if n >= 2 { d[m * c + n - 2] } else { ZERO };
                let d1 = if m >= 1 { d[(m - 1) * c + n - 1] } else { ZERO };
                d[m * c + n] = (dr11 * z2 + r11 * d2) * f2 + (z1 * dsc + d1 * sc) * f1;
            }
        }
    }
}

/// The generator of `S(r e^{i phi}) = exp(r G)`, `G = (e^{-i phi} a^2 - e^{i phi} a^+^2) / 2`
/// (band 2), for the closed form `dS/dr = S G` of the executor's reverse pass: `up[n] =
/// G[n+2, n] = -e^{i phi} sqrt((n+1)(n+2)) / 2`, `down[n] = G[n-2, n] = e^{-i phi}
/// sqrt(n(n-1)) / 2`, and the two columns just past the cutoff, which the truncated product
/// `S G` misses: `ext[k c + m] = S[m, c + k]` (`m < c`, `k < 2`), the recurrence above at
/// `n = c, c + 1`, from the truncated matrix `u`.
pub fn generator(r: f64, phi: f64, c: usize, u: &[C], up: &mut [C], down: &mut [C], ext: &mut [C]) {
    let e = C::from_polar(1.0, phi);
    for n in 0..c {
        up[n] = -e * (0.5 * sq(n + 1) * sq(n + 2));
        down[n] = e.conj() * (0.5 * sq(n) * sq(n.saturating_sub(1)));
    }
    let sc = 1.0 / r.cosh();
    let r11 = e.conj() * r.tanh();
    // S[m, n] for any n < c + 2 (columns past the cutoff from `ext` as they are made).
    for k in 0..2 {
        let n = c + k;
        for m in 0..c {
            let at = |ext: &[C], m: usize, n: usize| -> C {
                if n < c {
                    u[m * c + n]
                } else {
                    ext[(n - c) * c + m]
                }
            };
            let z2 = if n >= 2 { at(ext, m, n - 2) } else { ZERO };
            let z1 = if m >= 1 { at(ext, m - 1, n - 1) } else { ZERO };
            // Odd m + n vanish; the recurrence gives their zeros too.
            let v = (r11 * z2 * sq(n - 1) + z1 * (sc * sq(m))) / sq(n);
            ext[k * c + m] = v;
        }
    }
}

/// `r` by its generator (band 2), `phi` by conjugation with `R(phi / 2)`.
const CLOSED: &[Option<ClosedForm>] = &[
    Some(ClosedForm::Generator {
        band: 2,
        generator: |a, c, u, up, down, ext| generator(a[0], a[1], c, u, up, down, ext),
    }),
    Some(ClosedForm::Conjugation(0.5)),
];

fn build_def(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    let (a0, a1, t) = (a[0], a[1], x.c);
    build_two(
        u,
        d,
        |u| matrix(a0, a1, t, u),
        |u, d0, d1| d_matrix(a0, a1, t, u, d0, d1),
    )
}

/// Sgate(r, phi): dense, `r` active, a real core at phase 0 (`S(r, phi) = R(phi / 2)
/// S(r, 0) R(-phi / 2)`).
pub const SGATE: GateDef = GateDef {
    active: &[0],
    closed: CLOSED,
    real_phase: Some(0.5),
    ..GateDef::new("Sgate", Form::Dense, build_def)
};

/// Squeezed(r, phi) = Sgate(r, phi) on a vacuum mode.
pub const SQUEEZED: GateDef = GateDef {
    name: "Squeezed",
    preparation: true,
    real_phase: None,
    ..SGATE
};
