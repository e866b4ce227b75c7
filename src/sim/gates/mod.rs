//! Gate matrices: one file per primitive (convention, `matrix`, `d_matrix`, and its `pub
//! const` [`def::GateDef`], registered in [`catalogue`]), the reference simulator's numeric
//! gate ([`gate::Gate`]), the composite gates' decompositions, and the shared
//! photon-number-sector layout of two-mode gates.
//!
//! One-mode dense gates write a row-major `cutoff x cutoff` matrix, `out[m * c + n] = <m|U|n>`.
//! Diagonal gates write `out[n] = <n|U|n>`. Two-mode gates write a [`SectorKind`]-structured
//! flat vector (see [`SectorTable`]): BSgate/MZgate/passive gates conserve n0 + n1
//! ([`SectorKind::Sum`]), S2gate conserves n0 - n1 ([`SectorKind::Diff`]).
//!
//! All matrix elements are the exact elements of the infinite-dimensional operator restricted
//! to n < cutoff, computed by the Gaussian-generating-function recurrences (as The Walrus does):
//! if `sum_k Z[k] x^k / sqrt(k!) = C exp(b.x + x^T R x / 2)` then
//! `sqrt(k_i + 1) Z[k + e_i] = b_i Z[k] + sum_j R_ij sqrt(k_j) Z[k - e_j]`, every term lowering
//! an index, so truncation never needs elements outside the cutoff. Derivatives are the
//! forward-mode derivatives of the same recurrences (exact), or phase identities
//! (`G(phi) = R(phi) G(0) R(-phi)` gives `dG/dphi = i (n_out - n_in) G`).
//!
//! Buffer lengths are the caller's contract: a wrong length is a programming error and panics.

pub mod bsgate;
pub mod catalogue;
pub mod ckgate;
pub mod composite;
pub mod def;
pub mod dgate;
pub mod displaced_squeezed;
pub mod exact;
pub mod gate;
pub mod gaussian_transform;
pub mod interferometer;
pub mod kgate;
pub mod loss;
pub mod mzgate;
pub mod passive;
pub mod rgate;
pub mod s2gate;
pub mod sgate;
pub mod vgate;
pub mod vgate_basis;

use num_complex::Complex64 as C;

pub(crate) const ZERO: C = C::new(0.0, 0.0);
pub(crate) const I: C = C::new(0.0, 1.0);

const SQRT_TABLE_LEN: usize = 1024;

fn sqrt_table() -> &'static [f64] {
    static T: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    T.get_or_init(|| (0..SQRT_TABLE_LEN).map(|n| (n as f64).sqrt()).collect())
}

fn inv_sqrt_table() -> &'static [f64] {
    static T: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        (0..SQRT_TABLE_LEN)
            .map(|n| if n == 0 { 0.0 } else { 1.0 / (n as f64).sqrt() })
            .collect()
    })
}

/// Runs `f` on the table `ph[c - 1 + k] = e^{i phi k}`, `k = -(c-1) ..= c-1` (negative `k` as
/// conjugates; `k = 0` ends as `1 - 0i`, the conjugate written last), kept per thread for the
/// last `(phi, c)`: a circuit that rebuilds a phased Dgate or BSgate with the same phase (the
/// reference simulator at every call) pays the `c` sine-cosine pairs, which cost more than
/// the Dgate recurrence itself, once. The executor splits phases off (`exec::gates::GateDef::
/// real_phase`) and builds these gates at phase 0, which skips the table.
pub(crate) fn with_phase_table<R>(phi: f64, c: usize, f: impl FnOnce(&[C]) -> R) -> R {
    thread_local! {
        static TABLE: std::cell::RefCell<(u64, Vec<C>)> =
            const { std::cell::RefCell::new((0, Vec::new())) };
    }
    TABLE.with(|cell| {
        let mut t = cell.borrow_mut();
        if t.0 != phi.to_bits() || t.1.len() != 2 * c {
            t.1.clear();
            t.1.resize(2 * c, ZERO);
            for k in 0..c {
                let z = C::from_polar(1.0, phi * k as f64);
                t.1[c - 1 + k] = z;
                t.1[c - 1 - k] = z.conj();
            }
            t.0 = phi.to_bits();
        }
        f(&t.1)
    })
}

/// sqrt(n) as f64 (the ladder-operator factor), from a table for small n.
#[inline]
pub(crate) fn sq(n: usize) -> f64 {
    match sqrt_table().get(n) {
        Some(v) => *v,
        None => (n as f64).sqrt(),
    }
}

/// 1/sqrt(n) (0 for n = 0), from a table for small n.
#[inline]
pub(crate) fn isq(n: usize) -> f64 {
    match inv_sqrt_table().get(n) {
        Some(v) => *v,
        None if n == 0 => 0.0,
        None => 1.0 / (n as f64).sqrt(),
    }
}

/// Which photon-number combination a two-mode gate conserves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SectorKind {
    /// n0 + n1 = N, sectors N = 0 ..= 2(c-1); states ordered by n0 increasing.
    Sum,
    /// n0 - n1 = delta, sectors delta = -(c-1) ..= c-1 (index delta + c - 1); states ordered
    /// by n1 increasing.
    Diff,
}

/// One sector: `len` states `(n0_lo + i, n1_lo + step1 * i)` for i in 0..len, and the dense
/// `len x len` block `data[start + i * len + j] = <state i| U |state j>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sector {
    pub start: usize,
    pub len: usize,
    pub n0_lo: usize,
    pub n1_lo: usize,
    /// +1 (Diff) or -1 (Sum).
    pub step1: isize,
}

impl Sector {
    /// The i-th state's (n0, n1).
    #[inline]
    pub fn state(&self, i: usize) -> (usize, usize) {
        (
            self.n0_lo + i,
            (self.n1_lo as isize + self.step1 * i as isize) as usize,
        )
    }
}

/// The sector layout of a two-mode gate at one cutoff. Build once per (kind, cutoff) and reuse.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SectorTable {
    pub kind: SectorKind,
    pub cutoff: usize,
    pub sectors: Vec<Sector>,
    /// Total number of stored elements (sum of len^2).
    pub total: usize,
    /// Largest sector length (= cutoff).
    pub max_len: usize,
}

impl SectorTable {
    pub fn new(kind: SectorKind, cutoff: usize) -> Self {
        let c = cutoff;
        let mut sectors = Vec::with_capacity(2 * c);
        let mut start = 0;
        if c > 0 {
            for s in 0..(2 * c - 1) {
                let sec = match kind {
                    SectorKind::Sum => {
                        let lo = s.saturating_sub(c - 1);
                        let hi = s.min(c - 1);
                        Sector {
                            start,
                            len: hi - lo + 1,
                            n0_lo: lo,
                            n1_lo: s - lo,
                            step1: -1,
                        }
                    }
                    SectorKind::Diff => {
                        let delta = s as isize - (c as isize - 1);
                        let n1_lo = if delta < 0 { (-delta) as usize } else { 0 };
                        let n0_lo = (n1_lo as isize + delta) as usize;
                        let len = c - n1_lo.max(n0_lo);
                        Sector {
                            start,
                            len,
                            n0_lo,
                            n1_lo,
                            step1: 1,
                        }
                    }
                };
                start += sec.len * sec.len;
                sectors.push(sec);
            }
        }
        SectorTable {
            kind,
            cutoff,
            sectors,
            total: start,
            max_len: c,
        }
    }

    /// (sector number, position in sector) of the two-mode state (n0, n1).
    #[inline]
    pub fn locate(&self, n0: usize, n1: usize) -> (usize, usize) {
        match self.kind {
            SectorKind::Sum => {
                let s = n0 + n1;
                (s, n0 - self.sectors[s].n0_lo)
            }
            SectorKind::Diff => {
                let s = (n0 + self.cutoff - 1) - n1;
                (s, n1 - self.sectors[s].n1_lo)
            }
        }
    }

    /// Flat index of <m, n| U |p, q> in sector data; `None` when it is structurally zero.
    #[inline]
    pub fn index(&self, m: usize, n: usize, p: usize, q: usize) -> Option<usize> {
        let (s, i) = self.locate(m, n);
        let (s2, j) = self.locate(p, q);
        if s != s2 {
            return None;
        }
        let sec = &self.sectors[s];
        Some(sec.start + i * sec.len + j)
    }

    /// Expand sector data into the dense tensor `T[((m * c + n) * c + p) * c + q]` =
    /// <m|_0 <n|_1 U |p>_0 |q>_1 (The Walrus layout; for tests and debugging).
    pub fn to_dense(&self, data: &[C]) -> Vec<C> {
        let c = self.cutoff;
        let mut t = vec![ZERO; c * c * c * c];
        for sec in &self.sectors {
            for i in 0..sec.len {
                let (m, n) = sec.state(i);
                for j in 0..sec.len {
                    let (p, q) = sec.state(j);
                    t[((m * c + n) * c + p) * c + q] = data[sec.start + i * sec.len + j];
                }
            }
        }
        t
    }
}

/// sqrt(n) and 1/sqrt(n) for n < len: the static tables when they are long enough, else
/// computed once here (only for cutoffs above 512).
pub(crate) struct SqrtTables {
    own: Option<(Vec<f64>, Vec<f64>)>,
}

impl SqrtTables {
    pub(crate) fn new(len: usize) -> Self {
        if len <= SQRT_TABLE_LEN {
            SqrtTables { own: None }
        } else {
            let a = (0..len).map(|n| (n as f64).sqrt()).collect();
            let b = (0..len)
                .map(|n| if n == 0 { 0.0 } else { 1.0 / (n as f64).sqrt() })
                .collect();
            SqrtTables { own: Some((a, b)) }
        }
    }

    pub(crate) fn sqrt(&self) -> &[f64] {
        match &self.own {
            Some((a, _)) => a,
            None => sqrt_table(),
        }
    }

    pub(crate) fn inv_sqrt(&self) -> &[f64] {
        match &self.own {
            Some((_, b)) => b,
            None => inv_sqrt_table(),
        }
    }
}
