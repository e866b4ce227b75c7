//! CKgate(kappa): cross-Kerr interaction `exp(i kappa n0 n1)`, diagonal on two modes, stored
//! on the diagonals of the n0 + n1 sector blocks (so the two-mode sector kernels apply it).

use super::def::{Ctx, Form, GateDef};
use super::{SectorTable, I, ZERO};
use num_complex::Complex64 as C;

/// Sector data (table of kind `Sum`): `<n0, n1|U|n0, n1> = e^{i kappa n0 n1}`, zero off the
/// diagonal; with `d_kappa`, `i n0 n1 e^{i kappa n0 n1}` on its diagonal.
pub fn matrix(kappa: f64, table: &SectorTable, u: &mut [C], mut d_kappa: Option<&mut [C]>) {
    assert_eq!(u.len(), table.total);
    u.fill(ZERO);
    if let Some(d) = d_kappa.as_deref_mut() {
        assert_eq!(d.len(), table.total);
        d.fill(ZERO);
    }
    let c = table.cutoff;
    for n0 in 0..c {
        for n1 in 0..c {
            if let Some(i) = table.index(n0, n1, n0, n1) {
                let k = (n0 * n1) as f64;
                let z = C::from_polar(1.0, kappa * k);
                u[i] = z;
                if let Some(d) = d_kappa.as_deref_mut() {
                    d[i] = I * k * z;
                }
            }
        }
    }
}

fn build_def(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    matrix(a[0], x.sum, u, d);
}

/// CKgate(kappa): n0 + n1 sectors (diagonal within them).
pub const CKGATE: GateDef = GateDef::new("CKgate", Form::SectorSum, build_def);
