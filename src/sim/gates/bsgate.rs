//! BSgate(theta, phi): the beamsplitter, in n0+n1 sectors.
//!
//! SF 0.23 convention: `B = exp(theta (e^{i phi} a0 a1^+ - e^{-i phi} a0^+ a1))`, so
//! `B|alpha, 0> = |alpha cos(theta), alpha e^{i phi} sin(theta)>`. Mode matrix
//! `W = [[cos t, -e^{-i phi} sin t], [e^{i phi} sin t, cos t]]` (see [`super::passive`]).

use super::def::{build_two, ClosedForm, Ctx, Form, GateDef};
use super::passive::{self, W2};
use super::{with_phase_table, SectorKind, SectorTable, I};
use num_complex::Complex64 as C;

/// The mode matrix W(theta, phi).
pub fn mode_matrix(theta: f64, phi: f64) -> W2 {
    let ct = C::new(theta.cos(), 0.0);
    let st = C::from_polar(theta.sin(), phi);
    [[ct, -st.conj()], [st, ct]]
}

/// Real mode matrix of BS(theta, 0).
fn real_w(theta: f64) -> [[f64; 2]; 2] {
    let (s, c) = theta.sin_cos();
    [[c, -s], [s, c]]
}

/// Multiply sector data by the phases `e^{i phi (n - q)}`: `B(theta, phi) = R1(phi) B(theta, 0)
/// R1(-phi)` with R1 the rotation of the second mode.
fn phase(phi: f64, table: &SectorTable, out: &mut [C]) {
    assert_eq!(table.kind, SectorKind::Sum, "BSgate uses n0 + n1 sectors");
    if phi == 0.0 {
        return;
    }
    let c = table.cutoff;
    with_phase_table(phi, c, |ph| {
        for sec in &table.sectors {
            for i in 0..sec.len {
                // In an n0 + n1 sector the second mode's number falls by one per state, so
                // n - q = j - i along the row: one contiguous run of the table.
                debug_assert_eq!(sec.state(i).1 + i, sec.n1_lo);
                let row = &mut out[sec.start + i * sec.len..sec.start + (i + 1) * sec.len];
                let run = &ph[c - 1 - i..c - 1 - i + sec.len];
                for (z, p) in row.iter_mut().zip(run) {
                    *z *= p;
                }
            }
        }
    })
}

/// Sector data of BSgate(theta, phi) (table of kind `Sum`): the real recurrence for
/// BS(theta, 0), then the phases `e^{i phi (n - q)}`.
pub fn matrix(theta: f64, phi: f64, table: &SectorTable, out: &mut [C]) {
    passive::matrix_real(&real_w(theta), table, out);
    phase(phi, table, out);
}

/// U into `u` and dU/dtheta into `d_theta` (sector data): what a caller that takes the phase
/// derivative in closed form (`dU/dphi = i [N_1, U]`, the executor's reverse pass) needs.
pub fn d_matrix_theta(theta: f64, phi: f64, table: &SectorTable, u: &mut [C], d_theta: &mut [C]) {
    let (s, c) = theta.sin_cos();
    passive::matrix_real_with_grad(&real_w(theta), &[[-s, -c], [c, -s]], table, u, d_theta);
    phase(phi, table, u);
    phase(phi, table, d_theta);
}

/// U into `u`, dU/dtheta into `d_theta`, dU/dphi into `d_phi` (all sector data).
pub fn d_matrix(
    theta: f64,
    phi: f64,
    table: &SectorTable,
    u: &mut [C],
    d_theta: &mut [C],
    d_phi: &mut [C],
) {
    d_matrix_theta(theta, phi, table, u, d_theta);
    // dB/dphi = i (n - q) B
    for sec in &table.sectors {
        for i in 0..sec.len {
            let n = sec.state(i).1 as f64;
            let at = sec.start + i * sec.len;
            let rows = d_phi[at..at + sec.len].iter_mut().zip(&u[at..at + sec.len]);
            for (j, (d, z)) in rows.enumerate() {
                *d = I * (n - sec.state(j).1 as f64) * z;
            }
        }
    }
}

/// The entries of `B(theta, phi)` in the columns just past the cutoff that the closed form
/// `dB/dtheta = B G`, `G = e^{i phi} a0 a1^+ - e^{-i phi} a0^+ a1`, needs in the truncated
/// space (see `exec::closed`): for every sector `N = c ..= 2c - 2` and row `m` of its
/// truncated block (in order), `ext[2e] = B[m, (N - c, c)]` and `ext[2e + 1] = B[m, (c, N -
/// c)]`, `e` counting those rows (`c (c - 1) / 2` in all). From the sector data `u` of the
/// truncated matrix by the recurrences of [`super::passive`] with the complex mode matrix:
/// lowering the input's second mode for the first column, its first mode for the second,
/// both reaching only entries inside the cutoff.
pub fn edge_columns(theta: f64, phi: f64, table: &SectorTable, u: &[C], ext: &mut [C]) {
    assert_eq!(table.kind, SectorKind::Sum, "BSgate uses n0 + n1 sectors");
    let c = table.cutoff;
    let w = mode_matrix(theta, phi);
    let inv = 1.0 / super::sq(c);
    let mut e = 0;
    for big_n in c..table.sectors.len() {
        let (sec, prev) = (table.sectors[big_n], table.sectors[big_n - 1]);
        // Entry (r0, N - 1 - r0) x (col0, N - 1 - col0) of sector N - 1.
        let at = |r0: usize, col0: usize| {
            u[prev.start + (r0 - prev.n0_lo) * prev.len + col0 - prev.n0_lo]
        };
        for i in 0..sec.len {
            let (m0, m1) = sec.state(i);
            // For N >= c both (m0 - 1, m1) and (m0, m1 - 1) lie in sector N - 1's block:
            // m0 >= N - c + 1 = prev.n0_lo + 1 and m1 = N - m0 >= 1.
            let down0 = |col0: usize| at(m0 - 1, col0);
            let down1 = |col0: usize| at(m0, col0);
            let (f0, f1) = (super::sq(m0), super::sq(m1));
            // Column (N - c, c): lower q = c by one, to (N - c, c - 1) in sector N - 1.
            let q = big_n - c;
            ext[2 * e] = (w[0][1] * f0 * down0(q) + w[1][1] * f1 * down1(q)) * inv;
            // Column (c, N - c): lower p = c by one, to (c - 1, N - c).
            ext[2 * e + 1] = (w[0][0] * f0 * down0(c - 1) + w[1][0] * f1 * down1(c - 1)) * inv;
            e += 1;
        }
    }
}

fn build_def(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    let (a0, a1, t) = (a[0], a[1], x.sum);
    build_two(
        u,
        d,
        |u| matrix(a0, a1, t, u),
        |u, d0, d1| d_matrix(a0, a1, t, u, d0, d1),
    )
}

/// BSgate(theta, phi): n0 + n1 sectors, a real core at phase 0 (`B(theta, phi) = R_0(-phi)
/// B(theta, 0) R_0(phi)` up to the global rotation), `theta` in closed form at phase 0.
pub const BSGATE: GateDef = GateDef {
    closed: &[
        Some(ClosedForm::Beamsplitter {
            edges: |a, t, u, ext| edge_columns(a[0], a[1], t, u, ext),
        }),
        // phi: split off as two Rgates (`real_phase`), so never live on the BSgate itself.
        None,
    ],
    real_phase: Some(-1.0),
    ..GateDef::new("BSgate", Form::SectorSum, build_def)
};
