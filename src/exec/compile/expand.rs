//! The `expand` pass of [`Circuit::compile`](crate::exec::Circuit::compile): every op as
//! primitive gates on the tape (composites decomposed, real cores' phases split off) with their
//! matrix storage, and the constant preparations as the initial per-mode states.

use super::*;

impl Plan {
    /// Every op as primitive gates on the tape (composites decomposed, real cores' phases
    /// split off) with their matrix storage, and the constant preparations as the initial
    /// per-mode states.
    pub(super) fn expand(&mut self, program: &Program) -> Result<(), ExecError> {
        let (c, modes) = (self.dims.cutoff, self.dims.modes);
        let tape = &mut self.tape;
        let mut touched = vec![false; modes];
        let (sum_len, diff_len) = (self.sum.data_len, self.diff.data_len);
        let data_len = |f: Form| match f {
            Form::Dense => c * c,
            Form::Diag => c,
            Form::SectorSum => sum_len,
            Form::SectorDiff | Form::Channel => diff_len,
            // The parametrised two-mode joint gates (exact CXgate, CZgate); a constant
            // joint gate's matrix lives with its kernel (below).
            Form::Joint => c * c * c * c,
        };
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
            if self.operators == Operators::Exact {
                exact::check(op)?;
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
                    self.init_modes[m] = init.clone();
                }
                continue;
            }
            if self.operators == Operators::Exact && exact::is_joint(op) {
                // One constant dense matrix on all the op's modes (`exact::joint_matrix`).
                let u = exact::joint_matrix(op, c, self.max_bytes)?;
                let bytes = self.joint_gates.iter().map(|j| j.2.len()).sum::<usize>() + u.len();
                if bytes as u128 * 16 > self.max_bytes as u128 {
                    return Err(ExecError::TooLarge {
                        what: "the exact multi-mode gates' matrices",
                        bytes: bytes as u128 * 16,
                        limit: self.max_bytes as u128,
                    });
                }
                self.joint_gates
                    .push((self.gates.len(), op.modes.clone(), u));
                self.gates.push(GateInst {
                    def: &exact::JOINT_DEF,
                    modes: [op.modes[0], op.modes[1]],
                    args: Vec::new(),
                    input_dep: false,
                    need_grad: false,
                    param_dep: false,
                    u: self.mats_len,
                    len: 0,
                    d: self.mats_len,
                    fuse: None,
                    by_matrix: Vec::new(),
                    build_derivs: false,
                    closed: None,
                    live: Vec::new(),
                    domains: Vec::new(),
                    span: op.span,
                });
                for &m in &op.modes {
                    touched[m] = true;
                }
                continue;
            }
            let parts = match &self.gauss[oi] {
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
                                self.init_modes[op.modes[*mode]] = ModeInit::Ket(k);
                            }
                            GaussStep::Thermal { mode, nbar } => {
                                let rho = crate::sim::dm::thermal_rho(*nbar, c)
                                    .map_err(|e| bad(e.to_string()))?;
                                self.init_modes[op.modes[*mode]] = ModeInit::Rho(rho);
                            }
                            GaussStep::Gate(f) => factors.push(*f),
                        }
                    }
                    factor_parts(tape, name, &op.modes, Ok(factors))?
                }
                None => match exact::exact_def(name) {
                    Some(d) if self.operators == Operators::Exact => vec![primitive(tape, op, d)?],
                    _ => expand(tape, op)?,
                },
            };
            let parts = split_real_phases(tape, parts)?;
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
                gates::check_arguments(def, tape, &ids, need_grad)?;
                let live: Vec<bool> = ids
                    .iter()
                    .map(|&i| tape.deps(i).input || tape.deps(i).param)
                    .collect();
                let len = data_len(def.form);
                if def.form == Form::Joint {
                    // Matrix and derivative, c^4 each; checked before sizing anything.
                    let bytes = (c as u128).pow(4) * 2 * 16;
                    if bytes > self.max_bytes as u128 {
                        return Err(ExecError::TooLarge {
                            what: "an exact two-mode gate's matrix and derivative",
                            bytes,
                            limit: self.max_bytes as u128,
                        });
                    }
                }
                let u = self.mats_len;
                let d = u + len;
                self.mats_len = d + len * ids.len();
                self.has_vgate |= def.vgate_basis;
                let m1 = if def.form.modes() == 2 {
                    gate_modes[1]
                } else {
                    0
                };
                self.gates.push(GateInst {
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
                    domains: live_domains(def, &live),
                    live,
                    span: op.span,
                });
            }
            for &m in &op.modes {
                touched[m] = true;
            }
        }
        Ok(())
    }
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
