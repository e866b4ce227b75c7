//! Expectation values of one-mode observables on the executor's state vector (pure or mixed)
//! and their cotangents with respect to the state, for seeding the reverse pass.
//!
//! Conventions (SF 0.23, hbar = 2, unnormalised state): `x_phi = e^{-i phi} a + e^{i phi} a^+`
//! (so `x = a + a^+`, `p = -i (a - a^+)`); `var(x_phi) = Tr(rho [x_phi^2]) - Tr(rho x_phi)^2`
//! where `[x_phi^2]` is the cutoff block of the *true* square
//! `e^{-2i phi} a^2 + e^{2i phi} a^+^2 + 2n + 1`, not the square of the truncated `x_phi`.
//!
//! Every expectation `E[A_k] = Re sum_{mn} A[n][m] R_k[n][m]` goes through the transposed
//! reduced density matrix `R_k[n][m] = rho_k[m][n]` of mode `k`, computed once per mode. The
//! cotangent of `L = Re sum B∘R_k` (B Hermitian) is `g = 2 B_k psi` for a ket and
//! `G = B_k ⊗ 1` for a density matrix (with `dL = Re <G, d rho>`).
//!
//! Trailing loss channels split off at compile time ([`crate::exec::moments`]) act here: each
//! term's expectation is mapped affinely before the slots read it, and the cotangents are
//! pulled back through the transposed map before they seed the state.

use crate::exec::kernel::{dense_apply_banded, dense_weights_banded, Geometry};
use crate::exec::moments::{MomentMaps, TermMap};
use crate::ir::program::{ObservableKind, Stat};
use crate::ir::tape::ObsSlot;
use num_complex::Complex64 as C;

/// How many diagonals off the main one an operator matrix (`c x c`) reaches: 1 for `x_phi`,
/// 2 for its square, 0 for `n`. Entries further out are never read.
fn band_of(o: &[C], c: usize) -> usize {
    (0..c * c)
        .filter(|&i| o[i] != C::new(0.0, 0.0))
        .map(|i| (i / c).abs_diff(i % c))
        .max()
        .unwrap_or(0)
}

/// The one-mode matrix of an operator term, row-major `c x c`.
pub fn operator(kind: ObservableKind, squared: bool, c: usize) -> Vec<C> {
    let mut o = vec![C::new(0.0, 0.0); c * c];
    let phi = match kind {
        ObservableKind::X(_) => Some(0.0),
        ObservableKind::P(_) => Some(std::f64::consts::FRAC_PI_2),
        ObservableKind::Quad(_, phi) => Some(phi),
        _ => None,
    };
    match (kind, phi) {
        (_, Some(phi)) => {
            let e = C::from_polar(1.0, phi);
            if !squared {
                for n in 1..c {
                    let s = (n as f64).sqrt();
                    o[(n - 1) * c + n] = e.conj() * s; // e^{-i phi} a
                    o[n * c + n - 1] = e * s; // e^{i phi} a^+
                }
            } else {
                for n in 0..c {
                    o[n * c + n] = C::new(2.0 * n as f64 + 1.0, 0.0);
                    if n >= 2 {
                        let s = ((n * (n - 1)) as f64).sqrt();
                        o[(n - 2) * c + n] = (e * e).conj() * s;
                        o[n * c + n - 2] = e * e * s;
                    }
                }
            }
        }
        (ObservableKind::N(_), _) => {
            for n in 0..c {
                let v = n as f64;
                o[n * c + n] = C::new(if squared { v * v } else { v }, 0.0);
            }
        }
        _ => {
            for n in 0..c {
                o[n * c + n] = C::new(1.0, 0.0);
            }
        }
    }
    o
}

pub fn mode_of(kind: ObservableKind) -> usize {
    match kind {
        ObservableKind::X(m) | ObservableKind::P(m) | ObservableKind::N(m) => m,
        ObservableKind::Quad(m, _) => m,
        ObservableKind::Norm => 0,
    }
}

/// The observables of a circuit, compiled to operator terms.
#[derive(Clone, Debug)]
pub struct Observables {
    geom: Geometry,
    modes: usize,
    mixed: bool,
    /// Per term: mode and `c x c` operator.
    terms: Vec<(usize, Vec<C>)>,
    /// Per slot: (mean term, Some(square term) for a variance).
    slots: Vec<(usize, Option<usize>)>,
    /// Modes whose reduced matrix is needed, and how many diagonals of it (the widest band
    /// of that mode's operators).
    used_modes: Vec<bool>,
    band: Vec<usize>,
    /// Per term, the moment map of the trailing channels on its mode (identity without).
    term_maps: Vec<TermMap>,
    maps: MomentMaps,
    /// Workspaces: per mode `R_k`, per term expectation and adjoint (of the state's moments,
    /// `e`, and of the mapped ones, `em`), per mode accumulated B.
    r: Vec<Vec<C>>,
    e: Vec<f64>,
    e_adj: Vec<f64>,
    em: Vec<f64>,
    em_adj: Vec<f64>,
    /// Per mode, `Tr rho` (from `R_k`), which the maps' offsets multiply (the state is not
    /// normalised), and the cotangent of the identity those offsets put on the mode.
    norms: Vec<f64>,
    norm_adj: Vec<f64>,
    b: Vec<Vec<C>>,
    scratch: Vec<C>,
}

impl Observables {
    /// The observables `slots` of a `modes`-mode state at cutoff `c`, read through `maps`.
    pub fn new(
        slots: &[ObsSlot],
        modes: usize,
        c: usize,
        mixed: bool,
        maps: &MomentMaps,
    ) -> Observables {
        let axes = if mixed { 2 * modes } else { modes };
        let geom = Geometry::new(c, axes);
        let mut terms = Vec::new();
        let mut compiled = Vec::new();
        let mut term_maps = Vec::new();
        let mut used = vec![false; modes];
        for s in slots {
            let m = mode_of(s.kind).min(modes.saturating_sub(1));
            let map = maps.of(m);
            used[m] = true;
            terms.push((m, operator(s.kind, false, c)));
            let mean = terms.len() - 1;
            term_maps.push(TermMap::new(s.kind, false, &map, mean));
            let var = if s.stat == Stat::Var {
                terms.push((m, operator(s.kind, true, c)));
                term_maps.push(TermMap::new(s.kind, true, &map, mean));
                Some(terms.len() - 1)
            } else {
                None
            };
            compiled.push((mean, var));
        }
        let n_terms = terms.len();
        let mut band = vec![0; modes];
        for (m, o) in &terms {
            band[*m] = band[*m].max(band_of(o, c));
        }
        Observables {
            band,
            scratch: vec![C::new(0.0, 0.0); if mixed { 0 } else { geom.len }],
            geom,
            modes,
            mixed,
            terms,
            slots: compiled,
            used_modes: used,
            r: vec![vec![C::new(0.0, 0.0); c * c]; modes],
            e: vec![0.0; n_terms],
            e_adj: vec![0.0; n_terms],
            em: vec![0.0; n_terms],
            em_adj: vec![0.0; n_terms],
            norms: vec![0.0; modes],
            norm_adj: vec![0.0; modes],
            term_maps,
            maps: maps.clone(),
            b: vec![vec![C::new(0.0, 0.0); c * c]; modes],
        }
    }

    /// Fills `R_k` for the used modes from the final state.
    fn reduce(&mut self, state: &[C]) {
        let c = self.geom.c;
        for k in 0..self.modes {
            if !self.used_modes[k] {
                continue;
            }
            let r = &mut self.r[k];
            if !self.mixed {
                // R_k[n][m] = sum conj(psi[..n..]) psi[..m..]
                let band = self.band[k];
                dense_weights_banded(&self.geom, self.geom.stride(k), band, state, state, r);
            } else {
                // rho_k[m][n] = sum_rest rho[(rest, m), (rest, n)]; R_k[n][m] = rho_k[m][n].
                r.fill(C::new(0.0, 0.0));
                let kg = Geometry::new(c, self.modes);
                let s = kg.stride(k);
                let dim = kg.len;
                for base in (0..dim).filter(|i| (i / s).is_multiple_of(c)) {
                    for m in 0..c {
                        let i = base + m * s;
                        for n in 0..c {
                            let j = base + n * s;
                            r[n * c + m] += state[i * dim + j];
                        }
                    }
                }
            }
        }
    }

    /// Slot values from the final state into `out` (one per slot).
    pub fn values(&mut self, state: &[C], out: &mut [f64]) {
        self.reduce(state);
        for (t, (m, a)) in self.terms.iter().enumerate() {
            let r = &self.r[*m];
            self.e[t] = a
                .iter()
                .zip(r)
                .map(|(x, y)| x.re * y.re - x.im * y.im)
                .sum();
        }
        let c = self.geom.c;
        for (k, nk) in self.norms.iter_mut().enumerate() {
            *nk = if self.used_modes[k] {
                (0..c).map(|n| self.r[k][n * c + n].re).sum()
            } else {
                0.0
            };
        }
        for (t, tm) in self.term_maps.iter().enumerate() {
            let cross = tm.partner.map_or(0.0, |(p, k)| k * self.e[p]);
            let norm = self.norms[self.terms[t].0];
            self.em[t] = tm.scale * self.e[t] + cross + tm.offset * norm;
        }
        for (o, &(mean, var)) in out.iter_mut().zip(&self.slots) {
            *o = match var {
                None => self.em[mean],
                Some(sq) => self.em[sq] - self.em[mean] * self.em[mean],
            };
        }
    }

    /// The moment maps the observables are read through.
    pub fn maps(&self) -> &MomentMaps {
        &self.maps
    }

    /// Cotangent of `sum_s adj[s] * slot_s` with respect to the state (written into `g`);
    /// `values` must have been called on the same state. Returns false when all adjoints are 0.
    pub fn seed(&mut self, state: &[C], adj: &[f64], g: &mut [C]) -> bool {
        self.em_adj.fill(0.0);
        let mut any = false;
        for (&a, &(mean, var)) in adj.iter().zip(&self.slots) {
            if a == 0.0 {
                continue;
            }
            any = true;
            match var {
                None => self.em_adj[mean] += a,
                Some(sq) => {
                    self.em_adj[sq] += a;
                    self.em_adj[mean] -= 2.0 * self.em[mean] * a;
                }
            }
        }
        // Pull back through the (affine) moment maps: e_adj = J^T em_adj.
        self.e_adj.fill(0.0);
        self.norm_adj.fill(0.0);
        for (t, tm) in self.term_maps.iter().enumerate() {
            let w = self.em_adj[t];
            self.e_adj[t] += tm.scale * w;
            if let Some((p, k)) = tm.partner {
                self.e_adj[p] += k * w;
            }
            self.norm_adj[self.terms[t].0] += tm.offset * w;
        }
        g.fill(C::new(0.0, 0.0));
        if !any {
            return false;
        }
        for b in &mut self.b {
            b.fill(C::new(0.0, 0.0));
        }
        for (t, (m, a)) in self.terms.iter().enumerate() {
            let w = self.e_adj[t];
            if w != 0.0 {
                for (x, y) in self.b[*m].iter_mut().zip(a) {
                    *x += w * y;
                }
            }
        }
        let c = self.geom.c;
        for (b, &w) in self.b.iter_mut().zip(&self.norm_adj) {
            if w != 0.0 {
                for n in 0..c {
                    b[n * c + n] += w;
                }
            }
        }
        for k in 0..self.modes {
            if !self.used_modes[k] {
                continue;
            }
            let b = &self.b[k];
            if !self.mixed {
                dense_apply_banded(
                    &self.geom,
                    self.geom.stride(k),
                    self.band[k],
                    b,
                    state,
                    &mut self.scratch,
                );
                for (x, y) in g.iter_mut().zip(&self.scratch) {
                    *x += 2.0 * y;
                }
            } else {
                let kg = Geometry::new(c, self.modes);
                let s = kg.stride(k);
                let dim = kg.len;
                for base in (0..dim).filter(|i| (i / s).is_multiple_of(c)) {
                    for m in 0..c {
                        for n in 0..c {
                            g[(base + m * s) * dim + base + n * s] += b[m * c + n];
                        }
                    }
                }
            }
        }
        true
    }
}
