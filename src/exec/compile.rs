//! `Program -> Circuit`: resolves every op to a gate of the executor's catalogue, puts gate
//! arguments and outputs on one tape, lays out kernels and preallocates every buffer; also the
//! forward pass (`bind_params`, `eval`).

use crate::exec::closed::{ClosedPlan, Source};
use crate::exec::decompose::{
    array_arg, def, expand, factor_parts, gaussian_steps, value_f64, Part,
};
use crate::exec::gates::{self, ClosedForm, Ctx, Form, GateDef};
use crate::exec::kernel::{
    dense_apply, dense_apply_prepared, dense_prepare, dense_prepared_len, dense_real_apply,
    dense_real_apply_prepared, dense_real_prepare, diag_apply, sector_apply, sector_apply_real,
    sector_apply_transposed, sector_real_prepare, sector_real_prepared_len, sector_transpose,
    Geometry, SectorOffsets, SectorTable,
};
use crate::exec::observe::Observables;
use crate::exec::ExecError;
use crate::ir::program::{Arg, ObservableKind, Program, Stat, Value};
use crate::ir::tape::{Leaves, Node, NodeId, ObsSlot, Tape};
use crate::sim::gates as simg;
use crate::sim::gaussian::Step as GaussStep;
use num_complex::Complex64 as C;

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
}

impl Default for CompileOptions {
    fn default() -> Self {
        CompileOptions {
            cutoff: None,
            max_bytes: 1 << 30,
            mixed: false,
            closed_forms: true,
        }
    }
}

/// One output of the program, as a slice of the flat output vector.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputInfo {
    pub name: String,
    pub shape: Vec<usize>,
    pub offset: usize,
    pub len: usize,
}

/// Per-mode summary of the final state (unnormalised, hbar = 2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeStats {
    pub x: f64,
    pub p: f64,
    pub n: f64,
    pub var_x: f64,
    pub var_p: f64,
}

/// One gate instance: its catalogue entry, modes, argument nodes and matrix storage.
#[derive(Clone, Debug)]
pub(crate) struct GateInst {
    pub def: &'static GateDef,
    pub modes: [usize; 2],
    pub args: Vec<NodeId>,
    /// Some argument depends on an input: rebuilt on every evaluation.
    pub input_dep: bool,
    /// Some argument depends on a param or input: derivatives are needed.
    pub need_grad: bool,
    /// Some argument depends on a param: parameter gradients flow through this gate.
    pub param_dep: bool,
    /// Offset and length of the matrix in `mats`; derivatives follow at `d`, one per arg.
    pub u: usize,
    pub len: usize,
    pub d: usize,
    /// A dense gate fused at bind time from bound components (see [`Fusion`]); its `args` are
    /// the base's, then each left diagonal's, then each right diagonal's.
    pub fuse: Option<Fusion>,
    /// Per arg: it depends on a param or input (a constant arg's derivative is never used, so
    /// the reverse pass skips its contraction).
    pub live: Vec<bool>,
    /// Per arg: live and differentiated through its derivative matrix and a weights pass
    /// (the live args without a closed form, see `closed`).
    pub by_matrix: Vec<bool>,
    /// Build the derivative matrices (some arg is `by_matrix`, here or in the fused gate a
    /// component belongs to).
    pub build_derivs: bool,
    /// The closed-form derivatives of the other live args: an index into `Circuit::closed`.
    pub closed: Option<usize>,
}

/// `U = diag(prod left) A diag(prod right)`: bound diagonal gates (Rgate, Kgate) merged into
/// an adjacent bound dense gate `A` on the same mode (only gates on other modes, which
/// commute with them, lie between), so they cost no pass over the state. Derivatives:
/// `dU/d(arg of A) = L dA R`, `dU/d(arg of D_t) = (dD_t prod_{s != t} D_s) A R` (or on the
/// right), exact products of the components' own matrices and derivatives.
#[derive(Clone, Debug)]
pub(crate) struct Fusion {
    pub base: usize,
    pub left: Vec<usize>,
    pub right: Vec<usize>,
}

#[derive(Clone, Copy, Debug)]
pub(crate) enum KShape {
    /// `real`: the gate's matrix data is a real core (`GateDef::real_phase` at phase 0,
    /// not fused), applied in real arithmetic.
    Dense {
        s: usize,
        real: bool,
    },
    Diag {
        s: usize,
    },
    Sector {
        offs: usize,
        diff: bool,
    },
}

/// One linear map of the forward pass: gate `gate`'s matrix (or its conjugate) on some axes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct KernelInst {
    pub gate: usize,
    pub shape: KShape,
    pub conj: bool,
}

pub(crate) struct Tables {
    pub sum: SectorTable,
    pub diff: SectorTable,
    pub sim_sum: simg::SectorTable,
    pub sim_diff: simg::SectorTable,
    pub vgate: Option<simg::vgate::VgateBasis>,
    pub offsets: Vec<SectorOffsets>,
}

impl Tables {
    pub fn ctx(&self, c: usize) -> Ctx<'_> {
        Ctx {
            c,
            sum: &self.sum,
            diff: &self.diff,
            sim_sum: &self.sim_sum,
            sim_diff: &self.sim_diff,
            vgate: self.vgate.as_ref(),
        }
    }
}

/// A compiled, differentiable circuit. See the module docs of [`crate::exec`].
pub struct Circuit {
    pub(crate) modes: usize,
    pub(crate) cutoff: usize,
    pub(crate) mixed: bool,
    pub(crate) geom: Geometry,
    pub(crate) tape: Tape,
    pub(crate) n_params: usize,
    pub(crate) n_inputs: usize,
    pub(crate) outputs: Vec<OutputInfo>,
    pub(crate) out_nodes: Vec<NodeId>,
    pub(crate) gates: Vec<GateInst>,
    pub(crate) kernels: Vec<KernelInst>,
    pub(crate) tables: Tables,
    pub(crate) init: Vec<C>,
    pub(crate) bind_sched: Vec<NodeId>,
    pub(crate) input_sched: Vec<NodeId>,
    pub(crate) out_sched: Vec<NodeId>,
    pub(crate) nonobs_sched: Vec<NodeId>,
    pub(crate) input_gates: Vec<usize>,
    /// The input gates whose matrices `prepare_input` builds (the others share one of these).
    pub(crate) input_builds: Vec<usize>,
    pub(crate) obs: Observables,
    pub(crate) mats: Vec<C>,
    pub(crate) values: Vec<f64>,
    pub(crate) adj: Vec<f64>,
    pub(crate) params: Vec<f64>,
    pub(crate) free: Vec<f64>,
    pub(crate) input: Vec<f64>,
    pub(crate) states: Vec<C>,
    pub(crate) g: Vec<C>,
    pub(crate) g2: Vec<C>,
    pub(crate) w: Vec<C>,
    pub(crate) obs_vals: Vec<f64>,
    pub(crate) obs_adj: Vec<f64>,
    pub(crate) bound: bool,
    /// Input-dependent gates currently hold derivative matrices for `input`.
    pub(crate) input_derivs: bool,
    /// Some input-dependent gate depends on a param too, so parameter gradients need its
    /// derivative matrices (otherwise they only serve input gradients).
    pub(crate) input_gates_need_params: bool,
    /// The kept states and tape values are those of a forward pass after the last
    /// `bind_params` that [`Circuit::vjp`] can run the reverse pass on.
    pub(crate) vjp_ready: bool,
    pub(crate) active: Vec<bool>,
    pub(crate) param_names: Vec<String>,
    /// Reusable cotangent buffer for `jacobian`.
    pub(crate) obs_adj_cot: Vec<f64>,
    /// Product-state prefix: the leading one-mode kernels of a pure circuit act on a product
    /// state `v_0 ⊗ ... ⊗ v_{M-1}`, so they run on the `c`-vectors `v_k` (`c^2` work instead of
    /// `c^(M+1)`), and the full state is formed once after them (`states[prefix]`); the
    /// kept states `states[..prefix]` are not written.
    pub(crate) prefix: Prefix,
    /// Scratch of the dense kernels ([`crate::exec::kernel::dense_scratch_len`]).
    pub(crate) ks: Vec<C>,
    /// Prepared matrices ([`crate::exec::kernel::dense_prepare`]) of the bound dense kernels
    /// after the prefix, forward then adjoint, made by `bind_params`: the transposes,
    /// conjugates and `J` copies of a bound matrix are the same at every evaluation.
    pub(crate) prep: Vec<C>,
    /// Per kernel, the offset of its prepared matrices in `prep` (`usize::MAX`: none).
    pub(crate) prep_at: Vec<usize>,
    /// Per kernel: what its prepared data holds.
    pub(crate) prep_kind: Vec<PrepKind>,
    /// Per gate: `bind_params` composes its fused matrix (see `compose_fused`).
    pub(crate) fused_matrix: Vec<bool>,
    /// Closed-form derivative plans ([`crate::exec::closed`]), their coefficients (made with
    /// the gates' matrices), the coefficients' scratch and the group weights of one kernel.
    pub(crate) closed: Vec<ClosedPlan>,
    pub(crate) coefs: Vec<C>,
    pub(crate) closed_tmp: Vec<C>,
    pub(crate) group_w: Vec<C>,
}

/// What a kernel's prepared data in [`Circuit::prep`] holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum PrepKind {
    /// The complex matrices of `dense_prepare` or the transposed blocks of `sector_transpose`
    /// (or nothing, for kernels without prepared data).
    Plain,
    /// A real sector gate's padded real columns ([`crate::exec::kernel::sector_real_prepare`]).
    SectorReal,
    /// A dense gate `diag(l) A diag(r)` with a real core `A`: forward then adjoint
    /// [`crate::exec::kernel::dense_real_prepare`]; `left` / `right`: `l` / `r` are not 1
    /// (fused Rgates or Kgates on that side).
    DenseReal { left: bool, right: bool },
}

/// Buffers of the product-state prefix (see [`Circuit::prefix`]).
pub(crate) struct Prefix {
    /// Number of leading kernels run per mode (0: none).
    pub len: usize,
    /// One-axis geometry of a mode vector.
    pub geom: Geometry,
    /// Initial mode kets, `modes * c`.
    pub init: Vec<C>,
    /// Current mode vectors `v_k` (forward), `modes * c`.
    pub v: Vec<C>,
    /// Input vector of each prefix kernel (kept for the weights), `len * c`.
    pub kept: Vec<C>,
    /// Leading prefix kernels that do not depend on the input: `bind_params` runs them once
    /// (their kept vectors stay), leaving the mode vectors `v_fixed` the forward starts from.
    pub fixed: usize,
    pub v_fixed: Vec<C>,
    /// Mode cotangents `g_k` (reverse), `modes * c`, and a scratch vector of `c`.
    pub g: Vec<C>,
    pub tmp: Vec<C>,
}

impl Circuit {
    /// Compiles `program`. Errors for operations the executor does not run (measurements,
    /// preparations after gates on the same mode, unknown gates), bad arguments, and circuits
    /// whose buffers exceed `opts.max_bytes`.
    pub fn compile(program: &Program, opts: &CompileOptions) -> Result<Circuit, ExecError> {
        let c = opts.cutoff.or(program.cutoff).ok_or(ExecError::NoCutoff)?;
        if c == 0 {
            return Err(ExecError::BadCutoff);
        }
        let modes = program.modes.max(1);
        // Gaussian(V, r) preparations, decomposed up front: a mixed V (thermal factors) makes
        // the whole state a density matrix.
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
        // Channels and mixed preparations need a density matrix.
        let mixed = opts.mixed
            || gauss_mixed
            || program.ops.iter().any(|o| {
                matches!(o.name.as_str(), "Thermal" | "DensityMatrix")
                    || gates::lookup(&o.name).is_some_and(|d| d.form == Form::Channel)
            });
        let axes = if mixed { 2 * modes } else { modes };
        let too_large = |what: &'static str, bytes: u128| ExecError::TooLarge {
            what,
            bytes,
            limit: opts.max_bytes as u128,
        };
        let len128 = (c as u128)
            .checked_pow(axes as u32)
            .ok_or_else(|| too_large("state", u128::MAX))?;
        if len128 * 16 > opts.max_bytes as u128 {
            return Err(too_large("state", len128 * 16));
        }
        let geom = Geometry::new(c, axes);

        let mut tape = Tape::for_program(program);
        let mut gates_v: Vec<GateInst> = Vec::new();
        let mut touched = vec![false; modes];
        let mut init_modes: Vec<ModeInit> = vec![ModeInit::Ket(basis(0, c)); modes];
        let mut mats_len = 0usize;
        let tables_sum = SectorTable::new(c, false);
        let tables_diff = SectorTable::new(c, true);
        let data_len = |f: Form| match f {
            Form::Dense => c * c,
            Form::Diag => c,
            Form::SectorSum => tables_sum.data_len,
            Form::SectorDiff | Form::Channel => tables_diff.data_len,
        };
        let mut has_vgate = false;

        for (oi, op) in program.ops.iter().enumerate() {
            let name = op.name.as_str();
            let unsupported = |why: &str| ExecError::Unsupported {
                op: name.to_string(),
                why: why.to_string(),
            };
            let bad = |why: String| ExecError::BadArgument {
                op: name.to_string(),
                why,
            };
            for &m in &op.modes {
                if m >= modes {
                    return Err(bad(format!("mode {m} out of range")));
                }
            }
            // State preparations with constant arguments on untouched modes set the initial
            // product state; parametrised ones (Coherent, Squeezed, DisplacedSqueezed) are
            // gates on the vacuum below.
            if let Some(init) = constant_preparation(op, c)? {
                for &m in &op.modes {
                    if touched[m] {
                        return Err(unsupported(
                            "a preparation on a mode already acted on (would need a reset)",
                        ));
                    }
                    touched[m] = true;
                    init_modes[m] = init.clone();
                }
                continue;
            }
            let parts = match &gauss[oi] {
                Some(steps) => {
                    // Gaussian(V, r): the per-mode states of the Williamson decomposition
                    // become the initial product state, its GaussianTransform(S) and
                    // Xgate/Zgate factors are constant gates (see `gaussian_steps`).
                    for (i, &m) in op.modes.iter().enumerate() {
                        if touched[m] {
                            return Err(unsupported(
                                "a preparation on a mode already acted on (would need a reset)",
                            ));
                        }
                        if op.modes[..i].contains(&m) {
                            return Err(bad(format!("mode {m} listed twice")));
                        }
                    }
                    let mut factors = Vec::new();
                    for st in steps {
                        match st {
                            GaussStep::Prep { mode, prep } => {
                                let mut k = vec![C::new(0.0, 0.0); c];
                                prep.ket(c, &mut k).map_err(|e| bad(e.to_string()))?;
                                init_modes[op.modes[*mode]] = ModeInit::Ket(k);
                            }
                            GaussStep::Thermal { mode, nbar } => {
                                let rho = crate::sim::dm::thermal_rho(*nbar, c)
                                    .map_err(|e| bad(e.to_string()))?;
                                init_modes[op.modes[*mode]] = ModeInit::Rho(rho);
                            }
                            GaussStep::Gate(f) => factors.push(*f),
                        }
                    }
                    factor_parts(&mut tape, name, &op.modes, Ok(factors))?
                }
                None => expand(&mut tape, op)?,
            };
            let parts = split_real_phases(&mut tape, parts)?;
            let prep = matches!(name, "Coherent" | "Squeezed" | "DisplacedSqueezed");
            for &m in &op.modes {
                if prep && touched[m] {
                    return Err(unsupported(
                        "a preparation on a mode already acted on (would need a reset)",
                    ));
                }
            }
            for (def, ids, gate_modes) in parts {
                if gate_modes.len() != def.form.modes() {
                    return Err(bad(format!(
                        "acts on {} mode(s), got {}",
                        def.form.modes(),
                        gate_modes.len()
                    )));
                }
                if def.form.modes() == 2 && gate_modes[0] == gate_modes[1] {
                    return Err(bad("the two modes must differ".to_string()));
                }
                for &id in &ids {
                    if tape.deps(id).measured {
                        return Err(unsupported(
                            "measured values (feed-forward) are not supported yet",
                        ));
                    }
                }
                let input_dep = ids.iter().any(|&i| tape.deps(i).input);
                let need_grad = ids
                    .iter()
                    .any(|&i| tape.deps(i).input || tape.deps(i).param);
                let param_dep = ids.iter().any(|&i| tape.deps(i).param);
                let live: Vec<bool> = ids
                    .iter()
                    .map(|&i| tape.deps(i).input || tape.deps(i).param)
                    .collect();
                let len = data_len(def.form);
                let u = mats_len;
                let d = u + len;
                mats_len = d + len * ids.len();
                has_vgate |= def.name == "Vgate";
                let m1 = if def.form.modes() == 2 {
                    gate_modes[1]
                } else {
                    0
                };
                gates_v.push(GateInst {
                    def,
                    modes: [gate_modes[0], m1],
                    args: ids,
                    input_dep,
                    need_grad,
                    param_dep,
                    u,
                    len,
                    d,
                    fuse: None,
                    by_matrix: live.clone(),
                    build_derivs: need_grad,
                    closed: None,
                    live,
                });
            }
            for &m in &op.modes {
                touched[m] = true;
            }
        }

        // Outputs.
        let mut outputs = Vec::new();
        let mut out_nodes = Vec::new();
        for o in &program.outputs {
            let offset = out_nodes.len();
            for e in &o.elements {
                out_nodes.push(tape.add_output(e)?);
            }
            outputs.push(OutputInfo {
                name: o.name.clone(),
                shape: o.shape.clone(),
                offset,
                len: o.elements.len(),
            });
        }
        // Observables of each mode are always available for `mode_stats`; outputs add theirs.
        for slot in tape.observables() {
            let m = crate::exec::observe::mode_of(slot.kind);
            if slot.kind != ObservableKind::Norm && m >= modes {
                return Err(ExecError::BadArgument {
                    op: "output".to_string(),
                    why: format!("observable on mode {m}, but the circuit has {modes} mode(s)"),
                });
            }
        }

        // Kernels.
        let mut offsets: Vec<(usize, usize, bool, SectorOffsets)> = Vec::new();
        let mut offset_of = |a: usize, b: usize, diff: bool| -> usize {
            if let Some(i) = offsets
                .iter()
                .position(|(x, y, d, _)| *x == a && *y == b && *d == diff)
            {
                return i;
            }
            let t = if diff { &tables_diff } else { &tables_sum };
            offsets.push((a, b, diff, SectorOffsets::new(&geom, a, b, t)));
            offsets.len() - 1
        };
        let (absorbed, replaced) = plan_fusion(&mut gates_v, &mut mats_len, c);
        let mut kernels = Vec::new();
        for (gi0, gate0) in gates_v.iter().enumerate().take(absorbed.len()) {
            if absorbed[gi0] {
                continue;
            }
            let gi = replaced[gi0].unwrap_or(gi0);
            let gate = &gates_v[gi];
            debug_assert_eq!(gate.modes, gate0.modes);
            let [m0, m1] = gate.modes;
            let mut push = |shape: KShape, conj: bool| {
                kernels.push(KernelInst {
                    gate: gi,
                    shape,
                    conj,
                })
            };
            match gate.def.form {
                Form::Dense | Form::Diag => {
                    let real = gate.fuse.is_none() && real_core(&tape, gate);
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
                            offs: offset_of(m0, m1, diff),
                            diff,
                        },
                        false,
                    );
                    if mixed {
                        push(
                            KShape::Sector {
                                offs: offset_of(modes + m0, modes + m1, diff),
                                diff,
                            },
                            true,
                        );
                    }
                }
                Form::Channel => push(
                    KShape::Sector {
                        offs: offset_of(m0, modes + m0, true),
                        diff: true,
                    },
                    false,
                ),
            }
        }

        let states_len = (kernels.len() as u128 + 3) * len128;
        let total = states_len * 16 + mats_len as u128 * 16;
        if total > opts.max_bytes as u128 {
            return Err(too_large("kept states and gate matrices", total));
        }

        // Schedules (node ids increase, so each list is in evaluation order).
        let n_nodes = tape.len();
        let mut bind_sched = Vec::new();
        let mut input_sched = Vec::new();
        let mut out_sched = Vec::new();
        let mut nonobs_sched = Vec::new();
        for i in 0..n_nodes as NodeId {
            let d = tape.deps(i);
            if d.obs {
                out_sched.push(i);
            } else {
                nonobs_sched.push(i);
                if d.input {
                    input_sched.push(i);
                } else {
                    bind_sched.push(i);
                }
            }
        }

        let n_params = program.param_count();
        let mut active = vec![false; n_params];
        for g in &gates_v {
            for &a in g.def.active {
                for p in tape.params_of(g.args[a]) {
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

        let init = product_state(&init_modes, c, mixed);
        // Leading one-mode kernels of a pure circuit run on mode vectors (see `Prefix`).
        let prefix_len = if mixed {
            0
        } else {
            kernels
                .iter()
                .take_while(|k| matches!(k.shape, KShape::Dense { .. } | KShape::Diag { .. }))
                .count()
        };
        let mut prefix_init = Vec::new();
        if prefix_len > 0 {
            for m in &init_modes {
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
            fixed: kernels[..prefix_len]
                .iter()
                .take_while(|k| !gates_v[k.gate].input_dep)
                .count(),
            v_fixed: prefix_init.clone(),
            v: vec![C::new(0.0, 0.0); prefix_init.len()],
            g: vec![C::new(0.0, 0.0); prefix_init.len()],
            init: prefix_init,
            kept: vec![C::new(0.0, 0.0); prefix_len * c],
            tmp: vec![C::new(0.0, 0.0); c],
        };

        let closed = plan_closed_forms(
            &mut gates_v,
            &kernels[..prefix.len],
            &absorbed,
            &replaced,
            c,
            opts.closed_forms,
        );
        let coef_len = closed.last().map_or(0, |p| p.coef_at + p.coef_len());
        let group_w_len = closed.iter().map(|p| p.weights_len()).max().unwrap_or(0);

        let slots: Vec<ObsSlot> = tape.observables().to_vec();
        let obs = Observables::new(&slots, modes, c, mixed);
        let w_len = c * c.max(1) + tables_sum.data_len.max(tables_diff.data_len);
        let input_gates: Vec<usize> = (0..gates_v.len())
            .filter(|&i| gates_v[i].input_dep)
            .collect();
        // Input gates equal to an earlier one (same gate, same argument nodes: the encoding
        // of a re-uploading circuit, once per layer) share its matrices, built once.
        let mut input_builds: Vec<usize> = Vec::new();
        for &i in &input_gates {
            let same = input_builds.iter().copied().find(|&j| {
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
                None => input_builds.push(i),
            }
        }
        let n_free = tape.free_names.len();
        let n_states = kernels.len() + 1;
        let len = geom.len;
        let plen = crate::exec::kernel::dense_prepared_len(c);
        let mut n_prep = 0;
        let prep_kind: Vec<PrepKind> = kernels
            .iter()
            .map(|k| {
                let g = &gates_v[k.gate];
                let base = g.fuse.as_ref().map_or(g, |f| &gates_v[f.base]);
                match k.shape {
                    // Real blocks: a real sector gate at phase 0 (`split_real_phases`
                    // splits other phases off).
                    KShape::Sector { diff: false, .. } if real_core(&tape, g) => {
                        PrepKind::SectorReal
                    }
                    KShape::Dense { .. } if real_core(&tape, base) => PrepKind::DenseReal {
                        left: g.fuse.as_ref().is_some_and(|f| !f.left.is_empty()),
                        right: g.fuse.as_ref().is_some_and(|f| !f.right.is_empty()),
                    },
                    _ => PrepKind::Plain,
                }
            })
            .collect();
        let prep_at: Vec<usize> = kernels
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let bound = !gates_v[k.gate].input_dep;
                // Dense: forward and adjoint matrices; sector: the transposed blocks (real
                // sector gates: padded real columns, see `sector_real_prepare`).
                let need = match k.shape {
                    KShape::Dense { .. } => 2 * plen,
                    KShape::Sector { diff: false, .. } if prep_kind[i] == PrepKind::SectorReal => {
                        sector_real_prepared_len(&tables_sum)
                    }
                    KShape::Sector { diff: false, .. } => tables_sum.data_len,
                    KShape::Sector { diff: true, .. } => tables_diff.data_len,
                    KShape::Diag { .. } => 0,
                };
                if i >= prefix.len && bound && need > 0 {
                    n_prep += need;
                    n_prep - need
                } else {
                    usize::MAX
                }
            })
            .collect();
        let input_gates_need_params = gates_v.iter().any(|g| g.input_dep && g.param_dep);
        // A fused gate's composed matrix serves only kernels that multiply by it: not those
        // prepared from its real core and phases (`PrepKind::DenseReal`).
        let fused_matrix = (0..gates_v.len())
            .map(|gi| {
                kernels.iter().enumerate().any(|(i, k)| {
                    k.gate == gi
                        && (prep_at[i] == usize::MAX
                            || !matches!(prep_kind[i], PrepKind::DenseReal { .. }))
                })
            })
            .collect();
        Ok(Circuit {
            modes,
            cutoff: c,
            mixed,
            n_params,
            n_inputs: program.input_count(),
            outputs,
            out_nodes,
            kernels,
            tables: Tables {
                sum: tables_sum,
                diff: tables_diff,
                sim_sum: simg::SectorTable::new(simg::SectorKind::Sum, c),
                sim_diff: simg::SectorTable::new(simg::SectorKind::Diff, c),
                vgate: if has_vgate {
                    Some(simg::vgate::VgateBasis::new(c))
                } else {
                    None
                },
                offsets: offsets.into_iter().map(|o| o.3).collect(),
            },
            init,
            bind_sched,
            input_sched,
            out_sched,
            nonobs_sched,
            input_gates,
            input_builds,
            obs,
            mats: vec![C::new(0.0, 0.0); mats_len],
            values: vec![0.0; n_nodes],
            adj: vec![0.0; n_nodes],
            params: vec![0.0; n_params],
            free: vec![0.0; n_free],
            input: vec![0.0; program.input_count()],
            states: vec![C::new(0.0, 0.0); n_states * len],
            g: vec![C::new(0.0, 0.0); len],
            g2: vec![C::new(0.0, 0.0); len],
            w: vec![C::new(0.0, 0.0); w_len],
            obs_vals: vec![0.0; slots.len()],
            obs_adj: vec![0.0; slots.len()],
            bound: false,
            input_derivs: false,
            input_gates_need_params,
            vjp_ready: false,
            active,
            param_names,
            obs_adj_cot: Vec::new(),
            prefix,
            ks: vec![C::new(0.0, 0.0); crate::exec::kernel::dense_scratch_len(len, c)],
            prep: vec![C::new(0.0, 0.0); n_prep],
            prep_at,
            prep_kind,
            fused_matrix,
            closed,
            coefs: vec![C::new(0.0, 0.0); coef_len],
            closed_tmp: vec![C::new(0.0, 0.0); crate::exec::closed::scratch_len(c)],
            group_w: vec![C::new(0.0, 0.0); group_w_len],
            gates: gates_v,
            geom,
            tape,
        })
    }
}

/// The initial state of one mode.
#[derive(Clone, Debug)]
enum ModeInit {
    Ket(Vec<C>),
    Rho(Vec<C>),
}

fn basis(n: usize, c: usize) -> Vec<C> {
    let mut v = vec![C::new(0.0, 0.0); c];
    v[n] = C::new(1.0, 0.0);
    v
}

fn const_args(op: &crate::ir::program::Op) -> Result<Vec<f64>, ExecError> {
    op.args
        .iter()
        // Catstate's `representation` ("real"/"complex") names a storage, not a value.
        .filter(|a| !matches!(a, Arg::Value(Value::Str(_))))
        .map(|a| match a {
            Arg::Value(v) => value_f64(&op.name, v),
            Arg::Expr(_) => Err(ExecError::Unsupported {
                op: op.name.clone(),
                why: "symbolic arguments of this preparation are not supported".to_string(),
            }),
        })
        .collect()
}

/// Preparations whose state is fixed at compile time (Vacuum, Fock, Catstate, Thermal, Ket,
/// DensityMatrix); `None` for everything else.
fn constant_preparation(
    op: &crate::ir::program::Op,
    c: usize,
) -> Result<Option<ModeInit>, ExecError> {
    let bad = |why: String| ExecError::BadArgument {
        op: op.name.clone(),
        why,
    };
    if matches!(
        op.name.as_str(),
        "Vacuum" | "Vac" | "Fock" | "Catstate" | "Thermal" | "Ket" | "DensityMatrix"
    ) && op.modes.len() != 1
    {
        return Err(bad("acts on one mode".to_string()));
    }
    Ok(Some(match op.name.as_str() {
        "Vacuum" | "Vac" => ModeInit::Ket(basis(0, c)),
        "Fock" => {
            let n = match op.args.first() {
                Some(Arg::Value(Value::Int(n))) if *n >= 0 => *n as usize,
                Some(Arg::Value(Value::Float(f))) if *f >= 0.0 && f.fract() == 0.0 => *f as usize,
                _ => return Err(bad("needs a non-negative integer photon number".to_string())),
            };
            if n >= c {
                return Err(bad(format!(
                    "photon number {n} is not below the cutoff {c}"
                )));
            }
            ModeInit::Ket(basis(n, c))
        }
        "Catstate" => {
            let a = const_args(op)?;
            let g = |i: usize| a.get(i).copied().unwrap_or(0.0);
            ModeInit::Ket(crate::sim::dm::cat_ket(g(0), g(1), g(2), c))
        }
        "Thermal" => {
            let a = const_args(op)?;
            let rho = crate::sim::dm::thermal_rho(a.first().copied().unwrap_or(0.0), c)
                .map_err(|e| bad(e.to_string()))?;
            ModeInit::Rho(rho)
        }
        "Ket" => {
            let a = array_arg(op)?;
            if a.len() > c {
                return Err(bad(format!("{} amplitudes exceed the cutoff {c}", a.len())));
            }
            let mut v = a;
            v.resize(c, C::new(0.0, 0.0));
            ModeInit::Ket(v)
        }
        "DensityMatrix" => {
            let a = array_arg(op)?;
            let n = (a.len() as f64).sqrt() as usize;
            if n * n != a.len() || n > c {
                return Err(bad(format!("needs an n x n matrix with n <= {c}")));
            }
            let mut r = vec![C::new(0.0, 0.0); c * c];
            for i in 0..n {
                for j in 0..n {
                    r[i * c + j] = a[i * n + j];
                }
            }
            ModeInit::Rho(r)
        }
        _ => return Ok(None),
    }))
}

/// The product of the per-mode initial states: a ket, or `rho = ⊗ rho_k` (kets as
/// projectors) laid out as `rho[i * c^M + j]`.
fn product_state(init: &[ModeInit], c: usize, mixed: bool) -> Vec<C> {
    let m = init.len();
    let kg = Geometry::new(c, m);
    let digit = |i: usize, k: usize| (i / kg.stride(k)) % c;
    if !mixed {
        return (0..kg.len)
            .map(|i| {
                init.iter()
                    .enumerate()
                    .map(|(k, s)| match s {
                        ModeInit::Ket(v) => v[digit(i, k)],
                        ModeInit::Rho(_) => C::new(0.0, 0.0),
                    })
                    .product()
            })
            .collect();
    }
    let mut out = vec![C::new(0.0, 0.0); kg.len * kg.len];
    for i in 0..kg.len {
        for j in 0..kg.len {
            out[i * kg.len + j] = init
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let (a, b) = (digit(i, k), digit(j, k));
                    match s {
                        ModeInit::Ket(v) => v[a] * v[b].conj(),
                        ModeInit::Rho(r) => r[a * c + b],
                    }
                })
                .product();
        }
    }
    out
}

/// Splits the phase off every part whose gate has a real core (`GateDef::real_phase`):
/// `U(.., phi) = R_a(k phi) U(.., 0) R_a(-k phi)` becomes `Rgate(-k phi)`, `U(.., 0)`,
/// `Rgate(k phi)` in order of application. The rotations fold into neighbouring dense gates,
/// the real gate takes half the arithmetic, and phi's derivative comes from the rotations'
/// closed forms. A constant phase 0 is left alone (nothing to split).
fn split_real_phases(tape: &mut Tape, parts: Vec<Part>) -> Result<Vec<Part>, ExecError> {
    let mut out = Vec::with_capacity(parts.len());
    for (d, mut ids, modes) in parts {
        let (Some(k), Some(&phi)) = (d.real_phase, ids.get(1)) else {
            out.push((d, ids, modes));
            continue;
        };
        if tape.node(phi) == Node::Const(0) {
            out.push((d, ids, modes));
            continue;
        }
        // theta = k phi, exactly phi or -phi for |k| = 1.
        let (theta, minus) = if k == 1.0 {
            (phi, tape.push(Node::Neg(phi)))
        } else if k == -1.0 {
            (tape.push(Node::Neg(phi)), phi)
        } else {
            let kc = tape.constant(k);
            let t = tape.push(Node::Binary(crate::ir::tape::Binary::Mul, phi, kc));
            (t, tape.push(Node::Neg(t)))
        };
        ids[1] = tape.constant(0.0);
        let a = vec![modes[0]];
        out.push((def("Rgate")?, vec![minus], a.clone()));
        out.push((d, ids, modes));
        out.push((def("Rgate")?, vec![theta], a));
    }
    Ok(out)
}

impl Circuit {
    pub fn modes(&self) -> usize {
        self.modes
    }
    pub fn cutoff(&self) -> usize {
        self.cutoff
    }
    /// True when the state is a density matrix.
    pub fn is_mixed(&self) -> bool {
        self.mixed
    }
    pub fn param_count(&self) -> usize {
        self.n_params
    }
    pub fn input_count(&self) -> usize {
        self.n_inputs
    }
    /// Length of the flat output vector.
    pub fn output_len(&self) -> usize {
        self.out_nodes.len()
    }
    pub fn outputs(&self) -> &[OutputInfo] {
        &self.outputs
    }
    /// Names of free `{parameters}`, in the order [`Circuit::set_free`] takes them.
    pub fn free_names(&self) -> &[String] {
        &self.tape.free_names
    }
    /// Flat parameter names (`name[i]` for arrays).
    pub fn param_names(&self) -> &[String] {
        &self.param_names
    }
    /// The scalar tape (for inspection).
    pub fn tape(&self) -> &Tape {
        &self.tape
    }

    /// `mask[i]` is true when flat param `i` feeds the magnitude of an active gate (Dgate r,
    /// Sgate r, S2gate r and their preparations): the parameters of the paper's L2 penalty.
    pub fn active_param_mask(&self) -> &[bool] {
        &self.active
    }

    /// Sets free `{parameters}` (unbinds: call [`Circuit::bind_params`] again).
    pub fn set_free(&mut self, values: &[f64]) -> Result<(), ExecError> {
        check_len("free parameter values", self.free.len(), values.len())?;
        self.free.copy_from_slice(values);
        self.bound = false;
        Ok(())
    }

    /// Binds the flat parameter vector: evaluates every input-independent tape node and builds
    /// every input-independent gate matrix (with derivatives where a param reaches it).
    pub fn bind_params(&mut self, params: &[f64]) -> Result<(), ExecError> {
        check_len("parameters", self.n_params, params.len())?;
        self.vjp_ready = false;
        self.params.copy_from_slice(params);
        let leaves = Leaves {
            inputs: &[],
            params: &self.params,
            free: &self.free,
            measured: &[],
            obs: &[],
        };
        self.tape
            .forward_subset(&leaves, &mut self.values, &self.bind_sched);
        let ctx = self.tables.ctx(self.cutoff);
        for g in self
            .gates
            .iter()
            .filter(|g| !g.input_dep && g.fuse.is_none())
        {
            build_gate(g, &self.values, &ctx, &mut self.mats, g.build_derivs);
        }
        for (g, &matrix) in self.gates.iter().zip(&self.fused_matrix) {
            if let Some(f) = &g.fuse {
                compose_fused(g, f, &self.gates, self.cutoff, &mut self.mats, matrix);
            }
        }
        for gi in 0..self.gates.len() {
            if !self.gates[gi].input_dep {
                self.fill_coefs(self.gates[gi].closed);
            }
        }
        let (c, plen) = (self.cutoff, dense_prepared_len(self.cutoff));
        for (i, (k, &at)) in self.kernels.iter().zip(&self.prep_at).enumerate() {
            if at == usize::MAX {
                continue;
            }
            let g = &self.gates[k.gate];
            let m = &self.mats[g.u..g.u + g.len];
            match (self.prep_kind[i], k.shape) {
                (PrepKind::SectorReal, _) => {
                    let t = &self.tables.sum;
                    let n = sector_real_prepared_len(t);
                    sector_real_prepare(t, m, &mut self.prep[at..at + n]);
                }
                (PrepKind::DenseReal { .. }, KShape::Dense { s, .. }) => {
                    let (mats, gates) = (&self.mats, &self.gates);
                    let (base, left, right) = match &g.fuse {
                        Some(f) => (&gates[f.base], &f.left[..], &f.right[..]),
                        None => (g, &[][..], &[][..]),
                    };
                    let core = &mats[base.u..base.u + base.len];
                    let l = |n: usize| phase_product(gates, left, mats, n);
                    let r = |n: usize| phase_product(gates, right, mats, n);
                    let cj = |z: C, on: bool| if on { z.conj() } else { z };
                    let conj = k.conj;
                    let (fwd, adj) = self.prep[at..at + 2 * plen].split_at_mut(plen);
                    // U = diag(l) A diag(r); U^H = diag(conj r) A^T diag(conj l); a bra axis
                    // (conj) conjugates both.
                    let (rf, lf) = (|n| cj(r(n), conj), |n| cj(l(n), conj));
                    dense_real_prepare(c, s, core, false, rf, lf, fwd);
                    let (la, ra) = (|n| cj(l(n), !conj), |n| cj(r(n), !conj));
                    dense_real_prepare(c, s, core, true, la, ra, adj);
                }
                (_, KShape::Dense { s, .. }) => {
                    let (fwd, adj) = self.prep[at..at + 2 * plen].split_at_mut(plen);
                    dense_prepare(c, s, m, k.conj, false, fwd);
                    dense_prepare(c, s, m, k.conj, true, adj);
                }
                (_, KShape::Sector { diff, .. }) => {
                    let t = if diff {
                        &self.tables.diff
                    } else {
                        &self.tables.sum
                    };
                    sector_transpose(t, m, &mut self.prep[at..at + t.data_len]);
                }
                (_, KShape::Diag { .. }) => {}
            }
        }
        self.run_prefix_head();
        self.bound = true;
        Ok(())
    }

    /// Evaluates input-dependent nodes and gates for `input` (with derivatives if `derivs`).
    pub(crate) fn prepare_input(&mut self, input: &[f64], derivs: bool) -> Result<(), ExecError> {
        if !self.bound {
            return Err(ExecError::Unbound);
        }
        check_len("input values", self.n_inputs, input.len())?;
        self.input.copy_from_slice(input);
        let leaves = Leaves {
            inputs: &self.input,
            params: &self.params,
            free: &self.free,
            measured: &[],
            obs: &[],
        };
        self.tape
            .forward_subset(&leaves, &mut self.values, &self.input_sched);
        let ctx = self.tables.ctx(self.cutoff);
        for &gi in &self.input_builds {
            let g = &self.gates[gi];
            build_gate(
                g,
                &self.values,
                &ctx,
                &mut self.mats,
                derivs && g.build_derivs,
            );
        }
        if derivs {
            for i in 0..self.input_gates.len() {
                self.fill_coefs(self.gates[self.input_gates[i]].closed);
            }
        }
        self.input_derivs = derivs;
        // The forward pass that follows serves parameter gradients when every gate they flow
        // through has its derivative matrices.
        self.vjp_ready = derivs || !self.input_gates_need_params;
        Ok(())
    }

    /// Makes the coefficients of closed-form plan `plan` from the current gate matrices.
    fn fill_coefs(&mut self, plan: Option<usize>) {
        if let Some(p) = plan {
            let pl = &self.closed[p];
            let coefs = &mut self.coefs[pl.coef_at..pl.coef_at + pl.coef_len()];
            let (gates, values, mats) = (&self.gates, &self.values, &self.mats);
            let sectors = &self.tables.sim_sum;
            pl.fill_coefs(gates, values, mats, sectors, &mut self.closed_tmp, coefs);
        }
    }

    /// The prefix's input-independent head, once per binding: its kernels from the initial
    /// kets, leaving the mode vectors `v_fixed` every forward pass starts from.
    fn run_prefix_head(&mut self) {
        let pre = &mut self.prefix;
        pre.v.copy_from_slice(&pre.init);
        self.run_prefix(0, self.prefix.fixed);
        let pre = &mut self.prefix;
        pre.v_fixed.copy_from_slice(&pre.v);
    }

    /// Prefix kernels `from..to` on the mode vectors `prefix.v`, keeping each one's input.
    fn run_prefix(&mut self, from: usize, to: usize) {
        let c = self.cutoff;
        let pre = &mut self.prefix;
        for (i, k) in self.kernels.iter().enumerate().take(to).skip(from) {
            let g = &self.gates[k.gate];
            let m = g.modes[0];
            let v = &mut pre.v[m * c..(m + 1) * c];
            let kept = &mut pre.kept[i * c..(i + 1) * c];
            kept.copy_from_slice(v);
            let mat = &self.mats[g.u..g.u + g.len];
            let ks = &mut self.ks;
            apply_kernel(
                &pre.geom,
                &self.tables,
                one_axis(k.shape),
                mat,
                k.conj,
                kept,
                v,
                ks,
            );
        }
    }

    /// Runs the kernels from the initial state, keeping every intermediate state (after the
    /// product-state prefix, which runs on mode vectors; its input-independent head ran in
    /// `bind_params`).
    pub(crate) fn run_states(&mut self) {
        let len = self.geom.len;
        let p = self.prefix.len;
        if p > 0 {
            let pre = &mut self.prefix;
            pre.v.copy_from_slice(&pre.v_fixed);
            self.run_prefix(self.prefix.fixed, p);
            outer_product(
                &self.prefix.v,
                self.cutoff,
                &mut self.states[p * len..(p + 1) * len],
            );
        } else {
            self.states[..len].copy_from_slice(&self.init);
        }
        for (i, k) in self.kernels.iter().enumerate().skip(p) {
            let (done, rest) = self.states.split_at_mut((i + 1) * len);
            let inp = &done[i * len..];
            let out = &mut rest[..len];
            let at = self.prep_at[i];
            match (k.shape, at != usize::MAX) {
                (KShape::Dense { s, .. }, true) => {
                    let pre = &self.prep[at..at + dense_prepared_len(self.cutoff)];
                    if let PrepKind::DenseReal { left, right } = self.prep_kind[i] {
                        let ks = &mut self.ks;
                        dense_real_apply_prepared(&self.geom, s, pre, right, left, inp, out, ks);
                    } else {
                        dense_apply_prepared(&self.geom, s, pre, inp, out);
                    }
                    continue;
                }
                (KShape::Sector { offs, diff }, true) => {
                    let t = if diff {
                        &self.tables.diff
                    } else {
                        &self.tables.sum
                    };
                    let offs = &self.tables.offsets[offs];
                    if self.prep_kind[i] == PrepKind::SectorReal {
                        let pre = &self.prep[at..at + sector_real_prepared_len(t)];
                        sector_apply_real(t, offs, pre, false, inp, out, &mut self.ks);
                    } else {
                        let pre = &self.prep[at..at + t.data_len];
                        sector_apply_transposed(t, offs, pre, k.conj, inp, out, &mut self.ks);
                    }
                    continue;
                }
                _ => {}
            }
            let g = &self.gates[k.gate];
            let m = &self.mats[g.u..g.u + g.len];
            apply_kernel(
                &self.geom,
                &self.tables,
                k.shape,
                m,
                k.conj,
                inp,
                out,
                &mut self.ks,
            );
        }
    }

    /// The final state of the last evaluation (ket amplitudes, or the density matrix row-major).
    pub fn final_state(&self) -> &[C] {
        let len = self.geom.len;
        &self.states[self.kernels.len() * len..(self.kernels.len() + 1) * len]
    }

    /// Observables and output nodes from the final state; writes the outputs.
    pub(crate) fn finish_outputs(&mut self, out: &mut [f64]) {
        let len = self.geom.len;
        let k = self.kernels.len();
        let fin = &self.states[k * len..(k + 1) * len];
        self.obs.values(fin, &mut self.obs_vals);
        let leaves = Leaves {
            inputs: &self.input,
            params: &self.params,
            free: &self.free,
            measured: &[],
            obs: &self.obs_vals,
        };
        self.tape
            .forward_subset(&leaves, &mut self.values, &self.out_sched);
        for (o, &n) in out.iter_mut().zip(&self.out_nodes) {
            *o = self.values[n as usize];
        }
    }

    /// Outputs for one input (params bound). Builds only the input-dependent gate matrices.
    pub fn eval(&mut self, input: &[f64], out: &mut [f64]) -> Result<(), ExecError> {
        check_len("output slots", self.out_nodes.len(), out.len())?;
        self.prepare_input(input, false)?;
        self.run_states();
        self.finish_outputs(out);
        Ok(())
    }

    /// Mean/variance of x and p, mean photon number per mode, and the squared norm of the
    /// final state of the last evaluation (allocates: for reporting, not hot loops).
    pub fn mode_stats(&self) -> (Vec<ModeStats>, f64) {
        let mut slots = Vec::new();
        for m in 0..self.modes {
            for kind in [
                ObservableKind::X(m),
                ObservableKind::P(m),
                ObservableKind::N(m),
            ] {
                slots.push(ObsSlot {
                    stat: Stat::Mean,
                    kind,
                });
            }
            for kind in [ObservableKind::X(m), ObservableKind::P(m)] {
                slots.push(ObsSlot {
                    stat: Stat::Var,
                    kind,
                });
            }
        }
        slots.push(ObsSlot {
            stat: Stat::Mean,
            kind: ObservableKind::Norm,
        });
        let mut o = Observables::new(&slots, self.modes, self.cutoff, self.mixed);
        let mut v = vec![0.0; slots.len()];
        o.values(self.final_state(), &mut v);
        let stats = v
            .chunks_exact(5)
            .map(|s| ModeStats {
                x: s[0],
                p: s[1],
                n: s[2],
                var_x: s[3],
                var_p: s[4],
            })
            .collect();
        (stats, v[v.len() - 1])
    }
}

pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), ExecError> {
    if expected != got {
        return Err(ExecError::Length {
            what,
            expected,
            got,
        });
    }
    Ok(())
}

/// `out = A inp` for kernel shape `shape` with matrix data `m` (`conj`: conj(A)).
#[allow(clippy::too_many_arguments)]
pub(crate) fn apply_kernel(
    geom: &Geometry,
    tables: &Tables,
    shape: KShape,
    m: &[C],
    conj: bool,
    inp: &[C],
    out: &mut [C],
    ks: &mut [C],
) {
    match shape {
        KShape::Dense { s, real: true } => dense_real_apply(geom, s, m, false, inp, out, ks),
        KShape::Dense { s, .. } => dense_apply(geom, s, m, conj, inp, out, ks),
        KShape::Diag { s } => diag_apply(geom, s, m, conj, inp, out),
        KShape::Sector { offs, diff } => {
            let t = if diff { &tables.diff } else { &tables.sum };
            sector_apply(t, &tables.offsets[offs], m, conj, inp, out, ks)
        }
    }
}

/// A one-mode kernel shape moved onto a one-axis (mode vector) geometry: stride 1.
pub(crate) fn one_axis(shape: KShape) -> KShape {
    match shape {
        KShape::Dense { real, .. } => KShape::Dense { s: 1, real },
        KShape::Diag { .. } => KShape::Diag { s: 1 },
        other => other,
    }
}

/// `out = v_0 ⊗ v_1 ⊗ ... ` for mode vectors of length `c` stored one after another (mode 0
/// the slowest axis), built in place from the back: entry `j` of the product of the first
/// `k` modes spreads to entries `j c .. j c + c - 1`, all at or after `j`.
pub(crate) fn outer_product(v: &[C], c: usize, out: &mut [C]) {
    let modes = v.len() / c.max(1);
    if modes == 0 {
        return;
    }
    out[..c].copy_from_slice(&v[..c]);
    let mut n = c;
    for k in 1..modes {
        let vk = &v[k * c..(k + 1) * c];
        for j in (0..n).rev() {
            let a = out[j];
            for (o, x) in out[j * c..(j + 1) * c].iter_mut().zip(vk) {
                *o = a * x;
            }
        }
        n *= c;
    }
}

/// Plans [`Fusion`]s: each bound diagonal gate joins the bound dense gate just before it on
/// its mode (as a left factor, also when that neighbour is a diagonal already joined to one),
/// else the bound dense gate just after it (right factor). Appends one fused gate per base
/// (storage from `mats_len`); returns per original gate whether it was absorbed, and the
/// fused gate that replaces a base.
fn plan_fusion(
    gates: &mut Vec<GateInst>,
    mats_len: &mut usize,
    c: usize,
) -> (Vec<bool>, Vec<Option<usize>>) {
    let n = gates.len();
    let touches =
        |g: &GateInst, m: usize| g.modes[0] == m || (g.def.form.modes() == 2 && g.modes[1] == m);
    let bound_dense = |g: &GateInst| g.def.form == Form::Dense && !g.input_dep;
    let mut into: Vec<Option<(usize, bool)>> = vec![None; n];
    for i in 0..n {
        let g = &gates[i];
        if g.def.form != Form::Diag || g.input_dep {
            continue;
        }
        let m = g.modes[0];
        let prev = (0..i).rev().find(|&j| touches(&gates[j], m));
        let target = match prev {
            Some(j) if bound_dense(&gates[j]) => Some((j, true)),
            Some(j) => match into[j] {
                Some((b, true)) => Some((b, true)),
                _ => None,
            },
            None => None,
        };
        into[i] = target.or_else(|| {
            let next = (i + 1..n).find(|&k| touches(&gates[k], m))?;
            bound_dense(&gates[next]).then_some((next, false))
        });
    }
    let mut absorbed = vec![false; n];
    let mut replaced = vec![None; n];
    for b in 0..n {
        let left: Vec<usize> = (0..n).filter(|&i| into[i] == Some((b, true))).collect();
        let right: Vec<usize> = (0..n).filter(|&i| into[i] == Some((b, false))).collect();
        if left.is_empty() && right.is_empty() {
            continue;
        }
        let base = &gates[b];
        let mut args = base.args.clone();
        let mut live = base.live.clone();
        let (mut need_grad, mut param_dep) = (base.need_grad, base.param_dep);
        for &t in left.iter().chain(&right) {
            args.extend_from_slice(&gates[t].args);
            live.extend_from_slice(&gates[t].live);
            need_grad |= gates[t].need_grad;
            param_dep |= gates[t].param_dep;
            absorbed[t] = true;
        }
        let len = c * c;
        let u = *mats_len;
        let d = u + len;
        *mats_len = d + len * args.len();
        let fused = GateInst {
            def: base.def,
            modes: base.modes,
            args,
            input_dep: false,
            need_grad,
            param_dep,
            u,
            len,
            d,
            fuse: Some(Fusion {
                base: b,
                left,
                right,
            }),
            by_matrix: live.clone(),
            build_derivs: need_grad,
            closed: None,
            live,
        };
        replaced[b] = Some(gates.len());
        gates.push(fused);
    }
    (absorbed, replaced)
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

/// Gate `g` has a real core at phase 0 (`GateDef::real_phase`; `split_real_phases` splits
/// other phases off), so its matrix data is real.
fn real_core(tape: &Tape, g: &GateInst) -> bool {
    g.def.real_phase.is_some() && g.args.get(1).map(|&a| tape.node(a)) == Some(Node::Const(0))
}

/// `prod_t D_t[n]` over the diagonal gates `list` (fused factors), in the order and with the
/// rounding of [`compose_fused`]: the phases of a real core's kernel and of its closed forms.
pub(crate) fn phase_product(gates: &[GateInst], list: &[usize], mats: &[C], n: usize) -> C {
    list.iter()
        .fold(C::new(1.0, 0.0), |acc, &t| acc * mats[gates[t].u + n])
}

/// Writes fused gate `g`'s matrix and derivatives from its components' (already built).
/// `matrix`: the fused matrix itself too (else only the derivative matrices).
fn compose_fused(
    g: &GateInst,
    f: &Fusion,
    gates: &[GateInst],
    c: usize,
    mats: &mut [C],
    matrix: bool,
) {
    let one = C::new(1.0, 0.0);
    // prod_t D_t[n] over `list`, with D_t replaced by its `j`-th derivative when
    // `swap == Some((t, j))`.
    let prod = |mats: &[C], list: &[usize], swap: Option<(usize, usize)>, n: usize| {
        list.iter().fold(one, |acc, &t| {
            let h = &gates[t];
            let v = match swap {
                Some((st, j)) if st == t => mats[h.d + j * h.len + n],
                _ => mats[h.u + n],
            };
            acc * v
        })
    };
    let base = &gates[f.base];
    // k == 0: the matrix; k >= 1: the derivative by fused arg k - 1, which differentiates the
    // base matrix (its own args) or one diagonal factor (`lswap`/`rswap`).
    for k in 0..=g.args.len() {
        if (k == 0 && !matrix) || (k > 0 && !g.by_matrix[k - 1]) {
            continue;
        }
        let (base_mat, lswap, rswap) = if k == 0 {
            (base.u, None, None)
        } else {
            let a = k - 1;
            if a < base.args.len() {
                (base.d + a * base.len, None, None)
            } else {
                // Find the diagonal component that owns fused arg `a`.
                let mut off = base.args.len();
                let mut found = (base.u, None, None);
                for (side, list) in [(true, &f.left), (false, &f.right)] {
                    for &t in list.iter() {
                        let na = gates[t].args.len();
                        if (off..off + na).contains(&a) {
                            let sw = Some((t, a - off));
                            found = if side {
                                (base.u, sw, None)
                            } else {
                                (base.u, None, sw)
                            };
                        }
                        off += na;
                    }
                }
                found
            }
        };
        let dst = if k == 0 { g.u } else { g.d + (k - 1) * g.len };
        for i in 0..c {
            let l = prod(mats, &f.left, lswap, i);
            for j in 0..c {
                let r = prod(mats, &f.right, rswap, j);
                mats[dst + i * c + j] = l * mats[base_mat + i * c + j] * r;
            }
        }
    }
}

/// Builds gate `g`'s matrix (and derivatives) from the current node values.
pub(crate) fn build_gate(g: &GateInst, values: &[f64], ctx: &Ctx, mats: &mut [C], derivs: bool) {
    let mut a = [0.0f64; 8];
    for (x, &id) in a.iter_mut().zip(&g.args) {
        *x = values[id as usize];
    }
    let (head, tail) = mats.split_at_mut(g.d);
    let u = &mut head[g.u..g.u + g.len];
    let d = if derivs {
        Some(&mut tail[..g.len * g.args.len()])
    } else {
        None
    };
    (g.def.build)(&a[..g.args.len()], ctx, u, d);
}
