//! `Program -> Circuit` as a sequence of named passes over a `Plan`:
//! `start -> expand -> add_outputs -> fuse -> layout -> schedule -> signature -> prefix ->
//! closed_forms -> share_inputs -> prepare -> allocate`, after the trailing loss channels are
//! split off as moment maps ([`crate::exec::moments::peel`]). Each pass reads what the earlier ones
//! fixed and adds its own part; the last one sizes every buffer, so nothing allocates later.

use crate::exec::circuit::{
    Circuit, ClosedForms, Dims, InputGates, OutputInfo, Prefix, Prepared, Schedules, Signature,
    Status, Workspace,
};
use crate::exec::closed::{ClosedPlan, Source};
use crate::exec::decompose::{def, expand, factor_parts, gaussian_steps, primitive, Part};
use crate::exec::exact::{self, Operators};
use crate::exec::fuse::plan_fusion;
use crate::exec::gates::{self, ClosedForm, Form};
use crate::exec::init_state::{basis, constant_preparation, product_state, ModeInit};
use crate::exec::instance::{
    live_domains, real_core, GateInst, JointMap, KShape, KernelInst, PrepKind, Tables,
};
use crate::exec::kernel::{
    dense_prepared_len, dense_scratch_len, joint_scratch_len, loss_prepared_len,
    sector_real_prepared_len, Geometry, SectorOffsets, SectorTable,
};
use crate::exec::moments::{self, MomentMaps};
use crate::exec::observe::Observables;
use crate::exec::phase_runs::PhaseRuns;
use crate::exec::ExecError;
use crate::ir::program::{ObservableKind, Program};
use crate::ir::tape::{Node, NodeId, ObsSlot, Tape};
use crate::sim::gates as simg;
use crate::sim::gaussian::Step as GaussStep;
use num_complex::Complex64 as C;

mod expand;

/// Options of [`Circuit::compile`].
#[derive(Clone, Debug)]
pub struct CompileOptions {
    /// Overrides the program's `cutoff_dim`.
    pub cutoff: Option<usize>,
    /// Refuse circuits whose buffers (all kept states and workspaces) exceed this many bytes.
    pub max_bytes: usize,
    /// Simulate a density matrix even without channels.
    pub mixed: bool,
    /// Differentiate one-mode gates in closed form where their catalogue entry has one
    /// (`GateDef::closed`, see [`crate::exec::closed`]); `false` takes every such argument
    /// through its derivative matrix and a weights pass instead (the same numbers to
    /// rounding, slower: for tests comparing the two).
    pub closed_forms: bool,
    /// SF's decompositions (the default) or the exact operators ([`Operators`]).
    pub operators: Operators,
    /// Split the trailing loss channels off as maps on the observables' moments
    /// ([`crate::exec::moments`]) instead of running them on a density matrix; `false` keeps
    /// every channel on the density matrix (the same numbers to rounding for pure loss: for
    /// tests comparing the two).
    pub moment_maps: bool,
}

impl Default for CompileOptions {
    fn default() -> Self {
        CompileOptions {
            cutoff: None,
            max_bytes: 1 << 30,
            mixed: false,
            closed_forms: true,
            operators: Operators::Sf,
            moment_maps: true,
        }
    }
}

/// The value the compile passes thread through: what each pass has fixed so far.
pub(crate) struct Plan {
    dims: Dims,
    /// Amplitudes of one state (`c^axes`), for the size checks.
    state_len: u128,
    max_bytes: usize,
    /// Per op, the steps of a `Gaussian(V, r)` preparation (decomposed up front, because a
    /// mixed `V` makes the whole state a density matrix).
    gauss: Vec<Option<Vec<GaussStep>>>,
    tape: Tape,
    gates: Vec<GateInst>,
    /// The initial state of each mode.
    init_modes: Vec<ModeInit>,
    /// Length of the gate matrix storage laid out so far.
    mats_len: usize,
    has_vgate: bool,
    sum: SectorTable,
    diff: SectorTable,
    outputs: Vec<OutputInfo>,
    out_nodes: Vec<NodeId>,
    /// Per original gate: folded into a fused gate; the fused gate that replaces a base.
    absorbed: Vec<bool>,
    replaced: Vec<Option<usize>>,
    kernels: Vec<KernelInst>,
    /// Sector offsets of each (axis a, axis b, difference sectors, on the pure head's ket
    /// geometry) a kernel uses.
    offsets: Vec<(usize, usize, bool, bool, SectorOffsets)>,
    closed: Vec<ClosedPlan>,
    input_gates: Vec<usize>,
    input_builds: Vec<usize>,
    operators: Operators,
    /// The joint gates (exact multi-mode operators): (gate, its modes, its matrix).
    joint_gates: Vec<(usize, Vec<usize>, Vec<C>)>,
    joint: Vec<JointMap>,
    /// The trailing channels split off as moment maps (see [`crate::exec::moments`]).
    maps: MomentMaps,
}

impl Circuit {
    /// Compiles `program`. Errors for operations the executor does not run (measurements,
    /// preparations after gates on the same mode, unknown gates), bad arguments, and circuits
    /// whose buffers exceed `opts.max_bytes`.
    pub fn compile(program: &Program, opts: &CompileOptions) -> Result<Circuit, ExecError> {
        let peeled = opts.moment_maps.then(|| moments::peel(program)).flatten();
        let (program, maps) = match &peeled {
            Some((p, m)) => (p, m.clone()),
            None => (program, MomentMaps::identity(program.modes.max(1))),
        };
        let mut plan = Plan::start(program, opts)?;
        plan.maps = maps;
        plan.expand(program)?;
        plan.add_outputs(program)?;
        plan.fuse();
        plan.layout()?;
        let schedules = plan.schedule();
        let signature = plan.signature(program);
        let (init, prefix) = plan.prefix()?;
        plan.closed_forms(prefix.len, opts.closed_forms);
        plan.share_inputs();
        let prepared = plan.prepare(prefix.len);
        Ok(plan.allocate(program, schedules, signature, init, prefix, prepared))
    }
}

impl Plan {
    /// Length of the weights buffer (a dense `c x c` block and the larger sector table's data).
    fn weights_len(&self) -> usize {
        let c = self.dims.cutoff;
        let joint = self.gates.iter().filter(|g| g.def.form == Form::Joint);
        let joint = joint.map(|g| g.len).max().unwrap_or(0);
        (c * c.max(1) + self.sum.data_len.max(self.diff.data_len)).max(joint)
    }

    /// The cutoff, the modes, the `Gaussian` steps, whether the state is a density matrix,
    /// and the state's size against the byte limit.
    fn start(program: &Program, opts: &CompileOptions) -> Result<Plan, ExecError> {
        let c = opts.cutoff.or(program.cutoff).ok_or(ExecError::NoCutoff)?;
        if c == 0 {
            return Err(ExecError::BadCutoff);
        }
        let modes = program.modes.max(1);
        let gauss: Vec<Option<Vec<GaussStep>>> = program
            .ops
            .iter()
            .map(|o| {
                if o.name == "Gaussian" {
                    gaussian_steps(o).map(Some)
                } else {
                    Ok(None)
                }
            })
            .collect::<Result<_, _>>()?;
        let gauss_mixed = gauss
            .iter()
            .flatten()
            .flatten()
            .any(|s| matches!(s, GaussStep::Thermal { .. }));
        // Channels (the trailing ones are already peeled off) and mixed preparations need a
        // density matrix: the same rule `check` sizes the state with.
        let mixed = opts.mixed
            || gauss_mixed
            || crate::ir::trailing::density_matrix_op(program, &[]).is_some();
        let axes = if mixed { 2 * modes } else { modes };
        let too_large = |what: &'static str, bytes: u128| ExecError::TooLarge {
            what,
            bytes,
            limit: opts.max_bytes as u128,
        };
        let state_len = (c as u128)
            .checked_pow(axes as u32)
            .ok_or_else(|| too_large("state", u128::MAX))?;
        if state_len * 16 > opts.max_bytes as u128 {
            return Err(too_large("state", state_len * 16));
        }
        let work = crate::ir::lints::gate_workspace_bytes(c);
        if work > opts.max_bytes as u128 {
            return Err(too_large("gate workspaces (they grow as cutoff^3)", work));
        }
        Ok(Plan {
            dims: Dims {
                modes,
                cutoff: c,
                mixed,
                geom: Geometry::new(c, axes),
                head: 0,
                ket_geom: Geometry::new(c, modes),
            },
            state_len,
            max_bytes: opts.max_bytes,
            gauss,
            tape: Tape::for_program(program),
            gates: Vec::new(),
            init_modes: vec![ModeInit::Ket(basis(0, c)); modes],
            mats_len: 0,
            has_vgate: false,
            sum: SectorTable::new(c, false),
            diff: SectorTable::new(c, true),
            outputs: Vec::new(),
            out_nodes: Vec::new(),
            absorbed: Vec::new(),
            replaced: Vec::new(),
            kernels: Vec::new(),
            offsets: Vec::new(),
            closed: Vec::new(),
            input_gates: Vec::new(),
            input_builds: Vec::new(),
            operators: opts.operators,
            joint_gates: Vec::new(),
            joint: Vec::new(),
            maps: MomentMaps::identity(modes),
        })
    }

    /// The program's outputs as tape nodes, and a check that every observable's mode exists
    /// (each mode's observables are always available for `mode_stats`).
    fn add_outputs(&mut self, program: &Program) -> Result<(), ExecError> {
        for o in &program.outputs {
            let offset = self.out_nodes.len();
            for e in &o.elements {
                self.out_nodes.push(self.tape.add_output(e)?);
            }
            self.outputs.push(OutputInfo {
                name: o.name.clone(),
                shape: o.shape.clone(),
                offset,
                len: o.elements.len(),
            });
        }
        let modes = self.dims.modes;
        for slot in self.tape.observables() {
            let m = crate::exec::observe::mode_of(slot.kind);
            if slot.kind != ObservableKind::Norm && m >= modes {
                return Err(ExecError::BadArgument {
                    op: "output".to_string(),
                    why: format!("observable on mode {m}, but the circuit has {modes} mode(s)"),
                });
            }
        }
        Ok(())
    }

    /// Bound diagonal gates folded into the bound dense gate next to them (see
    /// [`crate::exec::instance::Fusion`]).
    fn fuse(&mut self) {
        let (absorbed, replaced) =
            plan_fusion(&mut self.gates, &mut self.mats_len, self.dims.cutoff);
        self.absorbed = absorbed;
        self.replaced = replaced;
    }

    /// The kernels of the forward pass in order (a gate on the ket axes, then its conjugate
    /// on the bra axes of a density matrix) with the sector offsets they use, and the size of
    /// the kept states and gate matrices against the byte limit.
    fn layout(&mut self) -> Result<(), ExecError> {
        let Dims {
            modes,
            mixed,
            geom: dm_geom,
            ket_geom,
            ..
        } = &self.dims;
        let (modes, mixed) = (*modes, *mixed);
        let (tables_sum, tables_diff) = (&self.sum, &self.diff);
        let offsets = &mut self.offsets;
        let mut offset_of = |a: usize, b: usize, diff: bool, ket: bool| -> usize {
            if let Some(i) = offsets
                .iter()
                .position(|(x, y, d, k, _)| *x == a && *y == b && *d == diff && *k == ket)
            {
                return i;
            }
            let t = if diff { tables_diff } else { tables_sum };
            let g = if ket { ket_geom } else { dm_geom };
            offsets.push((a, b, diff, ket, SectorOffsets::new(g, a, b, t)));
            offsets.len() - 1
        };
        let gates_v = &self.gates;
        let kernels = &mut self.kernels;
        // The pure head (see `Dims::head`): a density matrix that starts pure runs its gates
        // before the first channel on the ket.
        let live = |gi0: usize| !self.absorbed[gi0];
        let mut in_head = mixed
            && self
                .init_modes
                .iter()
                .all(|m| matches!(m, ModeInit::Ket(_)))
            && (0..self.absorbed.len())
                .any(|gi0| live(gi0) && gates_v[gi0].def.form == Form::Channel);
        let mut head = 0;
        for (gi0, gate0) in gates_v.iter().enumerate().take(self.absorbed.len()) {
            if self.absorbed[gi0] {
                continue;
            }
            let gi = self.replaced[gi0].unwrap_or(gi0);
            let gate = &gates_v[gi];
            debug_assert_eq!(gate.modes, gate0.modes);
            let [m0, m1] = gate.modes;
            if in_head && gate.def.form == Form::Channel {
                in_head = false;
                head = kernels.len();
            }
            // In the head, one kernel per gate on the ket's axes; after it, `U` on the ket
            // axes and `conj(U)` on the bra axes of the density matrix.
            let (mixed, geom) = if in_head {
                (false, ket_geom)
            } else {
                (mixed, dm_geom)
            };
            let mut push = |shape: KShape, conj: bool| {
                kernels.push(KernelInst {
                    gate: gi,
                    shape,
                    conj,
                })
            };
            match gate.def.form {
                Form::Dense | Form::Diag => {
                    let real = gate.fuse.is_none() && real_core(&self.tape, gate);
                    let mk = |ax: usize| {
                        let s = geom.stride(ax);
                        if gate.def.form == Form::Dense {
                            KShape::Dense { s, real }
                        } else {
                            KShape::Diag { s }
                        }
                    };
                    push(mk(m0), false);
                    if mixed {
                        push(mk(modes + m0), true);
                    }
                }
                Form::SectorSum | Form::SectorDiff => {
                    let diff = gate.def.form == Form::SectorDiff;
                    push(
                        KShape::Sector {
                            offs: offset_of(m0, m1, diff, in_head),
                            diff,
                        },
                        false,
                    );
                    if mixed {
                        push(
                            KShape::Sector {
                                offs: offset_of(modes + m0, modes + m1, diff, false),
                                diff,
                            },
                            true,
                        );
                    }
                }
                Form::Channel => push(
                    KShape::Sector {
                        offs: offset_of(m0, modes + m0, true, false),
                        diff: true,
                    },
                    false,
                ),
                Form::Joint => {
                    // A constant one's matrix is in `joint_gates`; else it is the gate's own.
                    let mat = self.joint_gates.iter().position(|j| j.0 == gi);
                    let own = [m0, m1];
                    let on = mat.map_or(&own[..], |i| &self.joint_gates[i].1[..]);
                    self.joint.push(JointMap {
                        axes: on.to_vec(),
                        mat,
                    });
                    push(
                        KShape::Joint {
                            map: self.joint.len() - 1,
                        },
                        false,
                    );
                    if mixed {
                        self.joint.push(JointMap {
                            axes: on.iter().map(|&m| modes + m).collect(),
                            mat,
                        });
                        push(
                            KShape::Joint {
                                map: self.joint.len() - 1,
                            },
                            true,
                        );
                    }
                }
            }
        }
        self.dims.head = head;
        let states_len = (self.kernels.len() as u128 + 3) * self.state_len;
        let c = self.dims.cutoff;
        let joint_modes = self.joint_gates.iter().map(|j| j.1.len()).max();
        let scratch = dense_scratch_len(self.dims.geom.len, c)
            .max(joint_modes.map_or(0, |k| joint_scratch_len(c, k)));
        let joint_len: usize = self.joint_gates.iter().map(|j| j.2.len()).sum();
        let work_len = self.weights_len() + scratch + joint_len;
        let total = states_len * 16 + (self.mats_len + work_len) as u128 * 16;
        if total > self.max_bytes as u128 {
            return Err(ExecError::TooLarge {
                what: "kept states and gate matrices",
                bytes: total,
                limit: self.max_bytes as u128,
            });
        }
        Ok(())
    }

    /// The tape's nodes split by what they wait for: params (evaluated at binding), inputs
    /// (per evaluation), observables (after the circuit); node ids increase, so each list is
    /// in evaluation order.
    fn schedule(&self) -> Schedules {
        let mut s = Schedules::default();
        for i in 0..self.tape.len() as NodeId {
            let d = self.tape.deps(i);
            if d.obs {
                s.outputs.push(i);
            } else {
                s.rest.push(i);
                if d.input {
                    s.input.push(i);
                } else {
                    s.bind.push(i);
                }
            }
        }
        s
    }

    /// What the caller sees: the param and input counts, the flat param names and which
    /// params feed an active gate's magnitude.
    fn signature(&mut self, program: &Program) -> Signature {
        let n_params = program.param_count();
        let mut active = vec![false; n_params];
        for g in &self.gates {
            for &a in g.def.active {
                for p in self.tape.params_of(g.args[a]) {
                    if p < n_params {
                        active[p] = true;
                    }
                }
            }
        }
        let mut param_names = Vec::with_capacity(n_params);
        for p in &program.params {
            let n: usize = p.shape.iter().product();
            if p.shape.is_empty() {
                param_names.push(p.name.clone());
            } else {
                for i in 0..n {
                    param_names.push(format!("{}[{i}]", p.name));
                }
            }
        }
        Signature {
            n_params,
            n_inputs: program.input_count(),
            outputs: std::mem::take(&mut self.outputs),
            out_nodes: std::mem::take(&mut self.out_nodes),
            param_names,
            active,
        }
    }

    /// The initial state and the product-state prefix: the leading one-mode kernels of a
    /// pure circuit run on mode vectors (see [`Prefix`]).
    fn prefix(&self) -> Result<(Vec<C>, Prefix), ExecError> {
        let (c, head) = (self.dims.cutoff, self.dims.head);
        // A density matrix with a pure head starts as the ket, like a pure circuit.
        let mixed = self.dims.mixed && head == 0;
        let init = product_state(&self.init_modes, c, mixed);
        let prefix_len = if mixed {
            0
        } else {
            let pure = if self.dims.mixed {
                head
            } else {
                self.kernels.len()
            };
            self.kernels[..pure]
                .iter()
                .take_while(|k| matches!(k.shape, KShape::Dense { .. } | KShape::Diag { .. }))
                .count()
        };
        let mut prefix_init = Vec::new();
        if prefix_len > 0 {
            for m in &self.init_modes {
                match m {
                    ModeInit::Ket(v) => prefix_init.extend_from_slice(v),
                    ModeInit::Rho(_) => {
                        return Err(ExecError::Unsupported {
                            op: "initial state".to_string(),
                            why: "internal: a mixed preparation in a pure circuit".to_string(),
                        })
                    }
                }
            }
        }
        let prefix = Prefix {
            len: prefix_len,
            geom: Geometry::new(c, 1),
            fixed: self.kernels[..prefix_len]
                .iter()
                .take_while(|k| !self.gates[k.gate].input_dep)
                .count(),
            fixed_vectors: prefix_init.clone(),
            vectors: vec![C::new(0.0, 0.0); prefix_init.len()],
            cots: vec![C::new(0.0, 0.0); prefix_init.len()],
            init: prefix_init,
            kept: vec![C::new(0.0, 0.0); prefix_len * c],
            scratch: vec![C::new(0.0, 0.0); c],
        };
        Ok((init, prefix))
    }

    /// The closed-form derivative plans of the gates after the prefix (see
    /// [`plan_closed_forms`]).
    fn closed_forms(&mut self, prefix_len: usize, one_mode: bool) {
        self.closed = plan_closed_forms(
            &mut self.gates,
            &self.kernels[..prefix_len],
            &self.absorbed,
            &self.replaced,
            self.dims.cutoff,
            one_mode,
        );
    }

    /// The input-dependent gates; those equal to an earlier one (same gate, same argument
    /// nodes: the encoding of a re-uploading circuit, once per layer) share its matrices,
    /// built once.
    fn share_inputs(&mut self) {
        let gates_v = &mut self.gates;
        self.input_gates = (0..gates_v.len())
            .filter(|&i| gates_v[i].input_dep)
            .collect();
        for &i in &self.input_gates {
            let same = self.input_builds.iter().copied().find(|&j| {
                std::ptr::eq(gates_v[j].def, gates_v[i].def) && gates_v[j].args == gates_v[i].args
            });
            match same {
                Some(j) => {
                    let derivs = gates_v[i].build_derivs;
                    gates_v[j].build_derivs |= derivs;
                    let (u, d) = (gates_v[j].u, gates_v[j].d);
                    gates_v[i].u = u;
                    gates_v[i].d = d;
                }
                None => self.input_builds.push(i),
            }
        }
    }

    /// What `bind_params` prepares for each bound kernel after the prefix (the matrices a
    /// dense kernel multiplies by, transposed sector blocks, real columns or a real core's
    /// layout and phases) and where, and which fused gates need their composed matrix.
    fn prepare(&self, prefix_len: usize) -> Prepared {
        let (gates_v, tape) = (&self.gates, &self.tape);
        let plen = dense_prepared_len(self.dims.cutoff);
        let mut n_prep = 0;
        let kind: Vec<PrepKind> = self
            .kernels
            .iter()
            .map(|k| {
                let g = &gates_v[k.gate];
                let base = g.fuse.as_ref().map_or(g, |f| &gates_v[f.base]);
                match k.shape {
                    // Real blocks: a real sector gate at phase 0 (`split_real_phases`
                    // splits other phases off).
                    KShape::Sector { diff: false, .. } if real_core(tape, g) => {
                        PrepKind::SectorReal
                    }
                    // Pure loss only lowers photon numbers: its triangular kernel.
                    KShape::Sector { diff: true, .. } if g.def.name == "LossChannel" => {
                        PrepKind::Loss
                    }
                    KShape::Dense { .. } if real_core(tape, base) => PrepKind::DenseReal {
                        left: g.fuse.as_ref().is_some_and(|f| !f.left.is_empty()),
                        right: g.fuse.as_ref().is_some_and(|f| !f.right.is_empty()),
                    },
                    _ => PrepKind::Plain,
                }
            })
            .collect();
        let at: Vec<usize> = self
            .kernels
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let bound = !gates_v[k.gate].input_dep;
                // Dense: forward and adjoint matrices; sector: the transposed blocks (real
                // sector gates: padded real columns, see `sector_real_prepare`).
                let need = match k.shape {
                    KShape::Dense { .. } => 2 * plen,
                    KShape::Sector { diff: false, .. } if kind[i] == PrepKind::SectorReal => {
                        sector_real_prepared_len(&self.sum)
                    }
                    KShape::Sector { diff: false, .. } => self.sum.data_len,
                    KShape::Sector { diff: true, .. } if kind[i] == PrepKind::Loss => {
                        loss_prepared_len(self.dims.cutoff)
                    }
                    KShape::Sector { diff: true, .. } => self.diff.data_len,
                    KShape::Diag { .. } | KShape::Joint { .. } => 0,
                };
                if i >= prefix_len && bound && need > 0 {
                    n_prep += need;
                    n_prep - need
                } else {
                    usize::MAX
                }
            })
            .collect();
        // A fused gate's composed matrix serves only kernels that multiply by it: not those
        // prepared from its real core and phases (`PrepKind::DenseReal`).
        let fused_matrix = (0..gates_v.len())
            .map(|gi| {
                self.kernels.iter().enumerate().any(|(i, k)| {
                    k.gate == gi
                        && (at[i] == usize::MAX || !matches!(kind[i], PrepKind::DenseReal { .. }))
                })
            })
            .collect();
        let (geom, from) = (&self.dims.geom, prefix_len.max(self.dims.head));
        Prepared {
            data: vec![C::new(0.0, 0.0); n_prep],
            at,
            kind,
            fused_matrix,
            runs: PhaseRuns::plan(&self.kernels, gates_v, geom, self.dims.mixed, from),
        }
    }

    /// The circuit with every buffer its evaluations write, sized once here.
    fn allocate(
        self,
        program: &Program,
        schedules: Schedules,
        signature: Signature,
        init: Vec<C>,
        prefix: Prefix,
        prepared: Prepared,
    ) -> Circuit {
        let Dims {
            modes,
            cutoff: c,
            mixed,
            ..
        } = self.dims;
        let len = self.dims.geom.len;
        let coef_len = self.closed.last().map_or(0, |p| p.coef_at + p.coef_len());
        let group_w_len = self
            .closed
            .iter()
            .map(|p| p.weights_len())
            .max()
            .unwrap_or(0);
        let slots: Vec<ObsSlot> = self.tape.observables().to_vec();
        let obs = Observables::new(&slots, modes, c, mixed, &self.maps);
        let weights_len = self.weights_len();
        let joint_modes = self
            .joint_gates
            .iter()
            .map(|j| j.1.len())
            .max()
            .unwrap_or(0);
        let n_nodes = self.tape.len();
        let n_states = self.kernels.len() + 1;
        let inputs = InputGates {
            need_params: self.gates.iter().any(|g| g.input_dep && g.param_dep),
            gates: self.input_gates,
            builds: self.input_builds,
        };
        let work = Workspace {
            mats: vec![C::new(0.0, 0.0); self.mats_len],
            values: vec![0.0; n_nodes],
            adj: vec![0.0; n_nodes],
            params: vec![0.0; signature.n_params],
            free: vec![0.0; self.tape.free_names.len()],
            input: vec![0.0; program.input_count()],
            states: vec![C::new(0.0, 0.0); n_states * len],
            cot_out: vec![C::new(0.0, 0.0); len],
            cot_in: vec![C::new(0.0, 0.0); len],
            weights: vec![C::new(0.0, 0.0); weights_len],
            obs_vals: vec![0.0; slots.len()],
            obs_adj: vec![0.0; slots.len()],
            jacobian_cot: Vec::new(),
            scratch: vec![
                C::new(0.0, 0.0);
                dense_scratch_len(len, c).max(joint_scratch_len(c, joint_modes))
            ],
            head_ket: vec![
                C::new(0.0, 0.0);
                if self.dims.head > 0 {
                    self.dims.ket_geom.len
                } else {
                    0
                }
            ],
        };
        Circuit {
            kernels: self.kernels,
            tables: Tables {
                sum: self.sum,
                diff: self.diff,
                sim_sum: simg::SectorTable::new(simg::SectorKind::Sum, c),
                sim_diff: simg::SectorTable::new(simg::SectorKind::Diff, c),
                vgate: if self.has_vgate {
                    Some(simg::vgate::VgateBasis::new(c))
                } else {
                    None
                },
                offsets: self.offsets.into_iter().map(|o| o.4).collect(),
                joint: self.joint,
                joint_mats: self.joint_gates.into_iter().map(|j| j.2).collect(),
            },
            init,
            schedules,
            signature,
            inputs,
            obs,
            work,
            status: Status::default(),
            prefix,
            prepared,
            closed: ClosedForms {
                plans: self.closed,
                coefs: vec![C::new(0.0, 0.0); coef_len],
                scratch: vec![C::new(0.0, 0.0); crate::exec::closed::scratch_len(c)],
                weights: vec![C::new(0.0, 0.0); group_w_len],
            },
            gates: self.gates,
            dims: self.dims,
            tape: self.tape,
        }
    }
}

/// Plans the closed-form derivatives ([`crate::exec::closed`]) of every gate whose kernels
/// run after the product-state prefix (`prefix`: the prefix kernels, which take derivatives
/// from matrices on mode vectors), and marks which args still need derivative matrices and
/// which gates build them (a fused gate's components as the fused gate). `one_mode`: closed
/// forms of one-mode gates too (see [`CompileOptions::closed_forms`]).
fn plan_closed_forms(
    gates: &mut [GateInst],
    prefix: &[KernelInst],
    absorbed: &[bool],
    replaced: &[Option<usize>],
    c: usize,
    one_mode: bool,
) -> Vec<ClosedPlan> {
    let mut plans: Vec<ClosedPlan> = Vec::new();
    let mut coef_at = 0;
    for gi in 0..gates.len() {
        let component = gi < absorbed.len() && (absorbed[gi] || replaced[gi].is_some());
        let g = &gates[gi];
        if component || !g.need_grad || prefix.iter().any(|k| k.gate == gi) {
            continue;
        }
        let own = |gate: usize, j: usize| {
            let form = gates[gate].def.closed.get(j).copied().flatten()?;
            one_mode.then_some(Source::Own { gate, form })
        };
        // Per fused arg: the base's args, then each left factor's, then each right factor's.
        let mut sources: Vec<Option<Source>> = Vec::new();
        let (left, right) = match &g.fuse {
            None => {
                sources.extend((0..g.args.len()).map(|j| own(gi, j)));
                (Vec::new(), Vec::new())
            }
            Some(f) => {
                sources.extend((0..gates[f.base].args.len()).map(|j| own(f.base, j)));
                for (list, is_left) in [(&f.left, true), (&f.right, false)] {
                    for &t in list {
                        let def = gates[t].def;
                        sources.extend((0..gates[t].args.len()).map(|j| {
                            match def.closed.get(j).copied().flatten() {
                                Some(ClosedForm::Diagonal(h)) if one_mode => Some(if is_left {
                                    Source::Left(h)
                                } else {
                                    Source::Right(h)
                                }),
                                _ => None,
                            }
                        }));
                    }
                }
                (f.left.clone(), f.right.clone())
            }
        };
        let mut args = Vec::new();
        let mut by_matrix = g.live.clone();
        for (j, src) in sources.into_iter().enumerate() {
            if let (true, Some(src)) = (g.live[j], src) {
                args.push((g.args[j], src));
                by_matrix[j] = false;
            }
        }
        if args.is_empty() {
            continue;
        }
        let build_derivs = by_matrix.iter().any(|&b| b);
        let plan = ClosedPlan::new(args, left, right, c, coef_at);
        coef_at += plan.coef_len();
        let g = &mut gates[gi];
        g.by_matrix = by_matrix;
        g.build_derivs = build_derivs;
        g.closed = Some(plans.len());
        plans.push(plan);
        if let Some(f) = g.fuse.clone() {
            for t in std::iter::once(f.base).chain(f.left).chain(f.right) {
                gates[t].build_derivs &= build_derivs;
            }
        }
    }
    plans
}
