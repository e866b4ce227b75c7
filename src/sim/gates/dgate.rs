//! Dgate(r, phi): displacement.
//!
//! SF 0.23 convention: `D(alpha) = exp(alpha a^+ - alpha^* a)`, `alpha = r e^{i phi}` (r may be
//! negative). Generating function `e^{-r^2/2} exp(alpha x - alpha^* y + x y)` gives
//!   `D[0,0] = e^{-r^2/2},  sqrt(m) D[m,0] = alpha D[m-1,0]`,
//!   `sqrt(n) D[m,n] = -alpha^* D[m,n-1] + sqrt(m) D[m-1,n-1]`.
//! Built as the real `D(r, 0)` (alpha = r) and the phases of `D(r,phi) = R(phi) D(r,0)
//! R(-phi)`, `D[m,n] = e^{i phi (m - n)} D(r,0)[m,n]`. d/dr: forward mode of the real
//! recurrence, with the same phases. d/dphi: `dD/dphi[m,n] = i (m - n) D[m,n]`.

use super::def::{build_two, ClosedForm, Ctx, Form, GateDef};
use super::{sq, with_phase_table, I, ZERO};
use num_complex::Complex64 as C;

/// Row-major `cutoff x cutoff` matrix of Dgate(r, phi).
pub fn matrix(r: f64, phi: f64, cutoff: usize, out: &mut [C]) {
    build(r, phi, cutoff, out, None);
}

/// U into `u`, dU/dr into `d_r`, dU/dphi into `d_phi`.
pub fn d_matrix(r: f64, phi: f64, cutoff: usize, u: &mut [C], d_r: &mut [C], d_phi: &mut [C]) {
    build(r, phi, cutoff, u, Some(d_r));
    assert_eq!(d_phi.len(), cutoff * cutoff);
    for m in 0..cutoff {
        for n in 0..cutoff {
            d_phi[m * cutoff + n] = I * (m as f64 - n as f64) * u[m * cutoff + n];
        }
    }
}

/// The recurrence for the real `D(r, 0)` (`alpha = r`; and its r-derivative, forward mode),
/// column by column (each column needs only the previous one, so the rows pipeline), then
/// `D(r, phi)[m, n] = e^{i phi (m - n)} D(r, 0)[m, n]` (`D(r, phi) = R(phi) D(r, 0)
/// R(-phi)`). About as fast as the complex recurrence (docs/benchmarks_circuit.md, fourth
/// pass).
fn build(r: f64, phi: f64, c: usize, out: &mut [C], mut dr: Option<&mut [C]>) {
    assert_eq!(out.len(), c * c);
    if c == 0 {
        return;
    }
    let g = (-0.5 * r * r).exp();
    out[0] = C::new(g, 0.0);
    if let Some(d) = dr.as_deref_mut() {
        assert_eq!(d.len(), c * c);
        d[0] = C::new(-r * g, 0.0);
    }
    for m in 1..c {
        let f = 1.0 / sq(m);
        let prev = out[(m - 1) * c].re;
        out[m * c] = C::new(r * prev * f, 0.0);
        if let Some(d) = dr.as_deref_mut() {
            d[m * c] = C::new((prev + r * d[(m - 1) * c].re) * f, 0.0);
        }
    }
    for n in 1..c {
        let f = 1.0 / sq(n);
        for m in 0..c {
            let left = out[m * c + n - 1].re;
            let diag = if m > 0 {
                out[(m - 1) * c + n - 1].re
            } else {
                0.0
            };
            out[m * c + n] = C::new((sq(m) * diag - r * left) * f, 0.0);
            if let Some(d) = dr.as_deref_mut() {
                let dl = d[m * c + n - 1].re;
                let dd = if m > 0 {
                    d[(m - 1) * c + n - 1].re
                } else {
                    0.0
                };
                d[m * c + n] = C::new((sq(m) * dd - left - r * dl) * f, 0.0);
            }
        }
    }
    if phi == 0.0 {
        return;
    }
    with_phase_table(phi, c, |ph| {
        for mat in std::iter::once(out).chain(dr) {
            for (m, row) in mat.chunks_exact_mut(c).enumerate() {
                // ph[c - 1 + m - n] for n = 0, 1, ...: the run ph[m..m + c] backwards.
                for (z, p) in row.iter_mut().zip(ph[m..m + c].iter().rev()) {
                    *z = p * z.re;
                }
            }
        }
    })
}

/// The generator of `D(r e^{i phi}) = exp(r G)`, `G = e^{i phi} a^+ - e^{-i phi} a` (band 1),
/// for the closed form `dD/dr = D G` of the executor's reverse pass: `up[n] = G[n+1, n] =
/// e^{i phi} sqrt(n+1)`, `down[n] = G[n-1, n] = -e^{-i phi} sqrt(n)` (`down[0] = 0`), and
/// `ext[m] = D[m, c]` (`m < c`), the column just past the cutoff, which the truncated
/// product `D G` misses: the recurrence above at `n = c`, from the truncated matrix `u`.
pub fn generator(r: f64, phi: f64, c: usize, u: &[C], up: &mut [C], down: &mut [C], ext: &mut [C]) {
    let e = C::from_polar(1.0, phi);
    for n in 0..c {
        up[n] = e * sq(n + 1);
        down[n] = -e.conj() * sq(n);
    }
    if c == 0 {
        return;
    }
    let ac = (e * r).conj();
    let f = 1.0 / sq(c);
    for m in 0..c {
        let diag = if m > 0 { u[(m - 1) * c + c - 1] } else { ZERO };
        ext[m] = (sq(m) * diag - ac * u[m * c + c - 1]) * f;
    }
}

/// `r` by its generator (band 1), `phi` by conjugation with `R(phi)`.
const CLOSED: &[Option<ClosedForm>] = &[
    Some(ClosedForm::Generator {
        band: 1,
        generator: |a, c, u, up, down, ext| generator(a[0], a[1], c, u, up, down, ext),
    }),
    Some(ClosedForm::Conjugation(1.0)),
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

/// Dgate(r, phi): dense, `r` active, a real core at phase 0 (`D(r, phi) = R(phi) D(r, 0)
/// R(-phi)`).
pub const DGATE: GateDef = GateDef {
    active: &[0],
    closed: CLOSED,
    real_phase: Some(1.0),
    ..GateDef::new("Dgate", Form::Dense, build_def)
};

/// Coherent(r, phi) = Dgate(r, phi) on a vacuum mode.
pub const COHERENT: GateDef = GateDef {
    name: "Coherent",
    preparation: true,
    real_phase: None,
    ..DGATE
};
