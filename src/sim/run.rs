//! Running a resolved op list (gate name + numeric params + modes) on a Ket: the
//! [`Simulator`] that owns every cache and buffer and applies [`Gate`]s, and [`run_ops`].

use super::apply::{
    apply_1mode, apply_2mode, apply_diag, contract_1mode, contract_2mode, contract_diag, Which,
    Workspace,
};
use super::gates::def::Ctx;
use super::gates::gate::{Gate, Prep, Structure, MAX_ARGS};
use super::gates::vgate::VgateBasis;
use super::gates::{SectorKind, SectorTable, ZERO};
use super::state::Ket;
use super::SimError;
use num_complex::Complex64 as C;

/// Owns the per-cutoff caches (sector tables, Vgate eigenbasis) and every buffer, so that
/// building and applying gates allocates nothing after warm-up.
#[derive(Clone, Debug)]
pub struct Simulator {
    pub cutoff: usize,
    sum: SectorTable,
    diff: SectorTable,
    vbasis: Option<VgateBasis>,
    /// Matrix buffer (large enough for any structure).
    mat: Vec<C>,
    /// Derivative buffer: one slot per real argument of the last gate differentiated, grown
    /// on demand.
    dmat: Vec<C>,
    pub ws: Workspace,
}

impl Simulator {
    pub fn new(cutoff: usize) -> Self {
        let sum = SectorTable::new(SectorKind::Sum, cutoff);
        let diff = SectorTable::new(SectorKind::Diff, cutoff);
        let n = sum.total.max(diff.total).max(cutoff * cutoff);
        Simulator {
            cutoff,
            sum,
            diff,
            vbasis: None,
            mat: vec![ZERO; n],
            dmat: Vec::new(),
            ws: Workspace::new(),
        }
    }

    /// The sector table of a kind at this cutoff.
    pub fn table(&self, kind: SectorKind) -> &SectorTable {
        match kind {
            SectorKind::Sum => &self.sum,
            SectorKind::Diff => &self.diff,
        }
    }

    /// Stored length of a matrix of structure `s` at this cutoff.
    pub fn len_of(&self, s: Structure) -> usize {
        match s {
            Structure::Diagonal => self.cutoff,
            Structure::Dense1 => self.cutoff * self.cutoff,
            Structure::Sectors(k) => self.table(k).total,
        }
    }

    /// Runs the gate's builder ([`crate::sim::gates::def::GateDef::build`]) into the matrix
    /// buffer, and with `derivs` every derivative into the derivative buffer; returns the
    /// matrix length.
    fn build(&mut self, g: &Gate, derivs: bool) -> usize {
        let n = self.len_of(g.structure());
        if g.def().vgate_basis && self.vbasis.is_none() {
            self.vbasis = Some(VgateBasis::new(self.cutoff));
        }
        let nd = n * g.args().len();
        if derivs && self.dmat.len() < nd {
            self.dmat.resize(nd, ZERO);
        }
        let ctx = Ctx {
            c: self.cutoff,
            sum: &self.sum,
            diff: &self.diff,
            vgate: self.vbasis.as_ref(),
        };
        let d = if derivs {
            Some(&mut self.dmat[..nd])
        } else {
            None
        };
        (g.def().build)(g.args(), &ctx, &mut self.mat[..n], d);
        n
    }

    /// Build the gate's matrix into the internal buffer; returns it (length by structure).
    pub fn matrix(&mut self, g: &Gate) -> &[C] {
        let n = self.build(g, false);
        &self.mat[..n]
    }

    /// Build U and dU/darg_k for every real argument into internal buffers; returns (U,
    /// [dU/darg_0, dU/darg_1, ..]), the slots past the gate's arguments empty.
    pub fn d_matrix(&mut self, g: &Gate) -> (&[C], [&[C]; MAX_ARGS]) {
        let n = self.build(g, true);
        let mut d: [&[C]; MAX_ARGS] = [&[]; MAX_ARGS];
        for (k, slot) in d.iter_mut().enumerate().take(g.args().len()) {
            *slot = &self.dmat[k * n..(k + 1) * n];
        }
        (&self.mat[..n], d)
    }

    /// Apply an already built matrix `m` of structure `s` to a tensor of `axes` axes.
    #[allow(clippy::too_many_arguments)]
    pub fn apply_matrix(
        &mut self,
        data: &mut [C],
        axes: usize,
        s: Structure,
        m: &[C],
        modes: &[usize],
        which: Which,
    ) -> Result<(), SimError> {
        let c = self.cutoff;
        let two = matches!(s, Structure::Sectors(_));
        check_modes(modes, axes, if two { 2 } else { 1 })?;
        match s {
            Structure::Diagonal => apply_diag(data, axes, c, modes[0], m, which),
            Structure::Dense1 => apply_1mode(data, axes, c, modes[0], m, which, &mut self.ws),
            Structure::Sectors(k) => {
                let t = match k {
                    SectorKind::Sum => &self.sum,
                    SectorKind::Diff => &self.diff,
                };
                apply_2mode(data, axes, c, modes[0], modes[1], t, m, which, &mut self.ws)
            }
        }
        Ok(())
    }

    /// The contraction `C` of `g` (= dL/dpsi_out^*) with `psi_in` in the layout of a matrix of
    /// structure `s` on `modes` (into `out`, length `len_of(s)`), so that
    /// `dL/dt = 2 * re_dot(dU/dt, C)`.
    pub fn contract(
        &mut self,
        s: Structure,
        g: &[C],
        psi_in: &[C],
        axes: usize,
        modes: &[usize],
        out: &mut [C],
    ) -> Result<(), SimError> {
        let c = self.cutoff;
        let two = matches!(s, Structure::Sectors(_));
        check_modes(modes, axes, if two { 2 } else { 1 })?;
        match s {
            Structure::Diagonal => contract_diag(g, psi_in, axes, c, modes[0], out),
            Structure::Dense1 => contract_1mode(g, psi_in, axes, c, modes[0], out),
            Structure::Sectors(k) => {
                let t = match k {
                    SectorKind::Sum => &self.sum,
                    SectorKind::Diff => &self.diff,
                };
                contract_2mode(g, psi_in, axes, c, modes[0], modes[1], t, out, &mut self.ws)
            }
        }
        Ok(())
    }

    /// Build and apply a gate to a ket (U or, with `Which::Adjoint`, U^H).
    pub fn apply(
        &mut self,
        ket: &mut Ket,
        g: &Gate,
        modes: &[usize],
        which: Which,
    ) -> Result<(), SimError> {
        if ket.cutoff != self.cutoff {
            return Err(SimError::Shape(format!(
                "simulator cutoff {} but ket cutoff {}",
                self.cutoff, ket.cutoff
            )));
        }
        check_modes(modes, ket.modes, g.num_modes())?;
        let s = g.structure();
        self.matrix(g);
        let n = self.len_of(s);
        let m = std::mem::take(&mut self.mat);
        let r = self.apply_matrix(&mut ket.amps, ket.modes, s, &m[..n], modes, which);
        self.mat = m;
        r
    }
}

/// Check a gate's mode list against the state.
pub fn check_modes(modes: &[usize], axes: usize, want: usize) -> Result<(), SimError> {
    if modes.len() != want {
        return Err(SimError::BadOp(format!(
            "gate acts on {want} mode(s) but {} given",
            modes.len()
        )));
    }
    if let Some(&m) = modes.iter().find(|&&m| m >= axes) {
        return Err(SimError::BadMode {
            mode: m,
            modes: axes,
        });
    }
    if want == 2 && modes[0] == modes[1] {
        return Err(SimError::BadOp(format!(
            "two-mode gate on the same mode {} twice",
            modes[0]
        )));
    }
    Ok(())
}

/// One resolved operation: name as in the gate table, numeric parameters, modes.
#[derive(Clone, Debug, PartialEq)]
pub struct OpSpec {
    pub name: String,
    pub params: Vec<f64>,
    pub modes: Vec<usize>,
}

/// Run `ops` from the vacuum of `modes` modes at `cutoff` and return the final ket: the
/// primitive gates, the composite ones (Xgate, Zgate, Pgate, CXgate, CZgate, Fouriergate, as
/// SF decomposes them) and pure preparations on vacuum modes. Mixed-state ops (channels,
/// Thermal, ...) and array arguments go through [`super::dm::run_dm`].
pub fn run_ops(ops: &[OpSpec], modes: usize, cutoff: usize) -> Result<Ket, SimError> {
    let mut ket = Ket::vacuum(modes, cutoff)?;
    let mut sim = Simulator::new(cutoff);
    for op in ops {
        if let Some(prep) = Prep::from_name(&op.name, &op.params)? {
            check_modes(&op.modes, modes, 1)?;
            prepare_mode(&mut ket, op.modes[0], &prep)?;
            continue;
        }
        if let Some(nm) = super::gates::composite::num_modes(&op.name) {
            check_modes(&op.modes, modes, nm)?;
            if let Some(d) = super::gates::composite::decompose(&op.name, &op.params)? {
                for st in d.as_slice() {
                    let m = &st.modes[..st.gate.num_modes()];
                    let mm = [op.modes[m[0]], op.modes[*m.last().unwrap_or(&0)]];
                    sim.apply(&mut ket, &st.gate, &mm[..m.len()], Which::U)?;
                }
                continue;
            }
        }
        let g = Gate::from_name(&op.name, &op.params)?;
        sim.apply(&mut ket, &g, &op.modes, Which::U)?;
    }
    Ok(ket)
}

/// Replace `mode` of a pure state by `prep`. A ket can only do this when that mode is in the
/// vacuum and unentangled (all amplitude at n_mode = 0, as at the start of a circuit);
/// otherwise SF traces the mode out, which needs the mixed-state simulator.
pub fn prepare_mode(ket: &mut Ket, mode: usize, prep: &Prep) -> Result<(), SimError> {
    check_modes(&[mode], ket.modes, 1)?;
    let c = ket.cutoff;
    let s = ket.stride(mode);
    let mut phi = vec![ZERO; c];
    prep.ket(c, &mut phi)?;
    for chunk in ket.amps.chunks_exact_mut(c * s) {
        if chunk[s..].iter().any(|z| *z != ZERO) {
            return Err(SimError::BadOp(format!(
                "preparation on mode {mode}, which is not in the vacuum: needs the mixed-state simulator"
            )));
        }
        for n in (0..c).rev() {
            for j in 0..s {
                chunk[n * s + j] = chunk[j] * phi[n];
            }
        }
    }
    Ok(())
}
