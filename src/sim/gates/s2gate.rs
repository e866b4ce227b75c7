//! S2gate(r, phi): two-mode squeezing, in n0-n1 sectors.
//!
//! SF 0.23 convention: `S2 = exp(z a0^+ a1^+ - z^* a0 a1)`, `z = r e^{i phi}`. Disentangled,
//! `S2 = exp(tau a0^+ a1^+) sech(r)^(n0+n1+1) exp(-tau^* a0 a1)` with `tau = e^{i phi} tanh r`,
//! so `<m,n|S2|p,q>` has generating function
//! `sech r exp(tau a0 a1 - tau^* b0 b1 + sech r (a0 b0 + a1 b1))` and
//!   `Z[n,n,0,0] = sech r tau^n`,
//!   `sqrt(p) Z[m,n,p,0] = sech r sqrt(m) Z[m-1,n,p-1,0]`,
//!   `sqrt(q) Z[m,n,p,q] = sech r sqrt(n) Z[m,n-1,p,q-1] - tau^* sqrt(p) Z[m,n,p-1,q-1]`.
//! d/dr: forward mode of the recurrence. d/dphi: `S2(phi) = R0(phi) S2(r,0) R0(-phi)`, so
//! `dZ/dphi = i (m - p) Z`.

use super::def::{build_two, Ctx, Form, GateDef};
use super::{sq, SectorKind, SectorTable, I, ZERO};
use num_complex::Complex64 as C;

/// Sector data of S2gate(r, phi) (table of kind `Diff`).
pub fn matrix(r: f64, phi: f64, table: &SectorTable, out: &mut [C]) {
    build(r, phi, table, out, None);
}

/// U into `u`, dU/dr into `d_r`, dU/dphi into `d_phi`.
pub fn d_matrix(
    r: f64,
    phi: f64,
    table: &SectorTable,
    u: &mut [C],
    d_r: &mut [C],
    d_phi: &mut [C],
) {
    build(r, phi, table, u, Some(&mut *d_r));
    assert_eq!(d_phi.len(), table.total);
    for sec in &table.sectors {
        for i in 0..sec.len {
            let m = sec.state(i).0 as f64;
            for j in 0..sec.len {
                let p = sec.state(j).0 as f64;
                let k = sec.start + i * sec.len + j;
                d_phi[k] = I * (m - p) * u[k];
            }
        }
    }
}

fn build(r: f64, phi: f64, t: &SectorTable, out: &mut [C], mut dr: Option<&mut [C]>) {
    assert_eq!(t.kind, SectorKind::Diff, "S2gate uses n0-n1 sectors");
    assert_eq!(out.len(), t.total);
    if let Some(d) = dr.as_deref() {
        assert_eq!(d.len(), t.total);
    }
    let c = t.cutoff;
    if c == 0 {
        return;
    }
    let sc = 1.0 / r.cosh();
    let th = r.tanh();
    let e = C::from_polar(1.0, phi);
    let tau = e * th;
    let taus = tau.conj();
    let dsc = -sc * th;
    let dtau = e * (sc * sc);
    let dtaus = dtau.conj();
    // Column (p, q) lives in sector p - q; process columns by q then p so that every
    // referenced element (column q-1, or column p-1 at q = 0) is already known.
    for q in 0..c {
        for p in 0..c {
            let s = p + c - 1 - q;
            let sec = t.sectors[s];
            let j = q - sec.n1_lo;
            for i in 0..sec.len {
                let (m, n) = sec.state(i);
                let idx = sec.start + i * sec.len + j;
                if q == 0 && p == 0 {
                    // rows (n, n): sech r tau^n
                    let (z, dz) = if n == 0 {
                        (C::new(sc, 0.0), C::new(dsc, 0.0))
                    } else {
                        let k = idx - sec.len; // row n-1, same column
                        let d = dr.as_deref().map_or(ZERO, |d| d[k]);
                        (tau * out[k], dtau * out[k] + tau * d)
                    };
                    out[idx] = z;
                    if let Some(d) = dr.as_deref_mut() {
                        d[idx] = dz;
                    }
                } else if q == 0 {
                    let ps = t.sectors[s - 1];
                    // row (m-1, n) in sector p-1 (n1_lo = 0 there), column (p-1, 0) -> 0
                    let k = ps.start + n * ps.len;
                    let f = sq(m) / sq(p);
                    out[idx] = out[k] * (sc * f);
                    if let Some(d) = dr.as_deref_mut() {
                        d[idx] = (out[k] * dsc + d[k] * sc) * f;
                    }
                } else {
                    let inv = 1.0 / sq(q);
                    let mut z = ZERO;
                    let mut dz = ZERO;
                    if n >= 1 {
                        let ns = t.sectors[s + 1];
                        let k = ns.start + (n - 1 - ns.n1_lo) * ns.len + (q - 1 - ns.n1_lo);
                        let f = sq(n) * inv;
                        z += out[k] * (sc * f);
                        if let Some(d) = dr.as_deref() {
                            dz += (out[k] * dsc + d[k] * sc) * f;
                        }
                    }
                    if p >= 1 {
                        let k = idx - 1; // column (p-1, q-1): same sector, previous column
                        let f = sq(p) * inv;
                        z -= taus * out[k] * f;
                        if let Some(d) = dr.as_deref() {
                            dz -= (dtaus * out[k] + taus * d[k]) * f;
                        }
                    }
                    out[idx] = z;
                    if let Some(d) = dr.as_deref_mut() {
                        d[idx] = dz;
                    }
                }
            }
        }
    }
}

fn build_def(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    let (a0, a1, t) = (a[0], a[1], x.diff);
    build_two(
        u,
        d,
        |u| matrix(a0, a1, t, u),
        |u, d0, d1| d_matrix(a0, a1, t, u, d0, d1),
    )
}

/// S2gate(r, phi): n0 - n1 sectors, `r` active.
pub const S2GATE: GateDef = GateDef {
    active: &[0],
    ..GateDef::new("S2gate", Form::SectorDiff, build_def)
};
