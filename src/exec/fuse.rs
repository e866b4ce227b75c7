//! Fusion of bound diagonal gates (Rgate, Kgate) into the bound dense gate next to them on
//! their mode: the plan (a compile pass) and the fused matrices and derivatives (made at
//! every binding).

use crate::exec::gates::Form;
use crate::exec::instance::{Fusion, GateInst};
use num_complex::Complex64 as C;

/// Plans [`Fusion`]s: each bound diagonal gate joins the bound dense gate just before it on
/// its mode (as a left factor, also when that neighbour is a diagonal already joined to one),
/// else the bound dense gate just after it (right factor). Appends one fused gate per base
/// (storage from `mats_len`); returns per original gate whether it was absorbed, and the
/// fused gate that replaces a base.
pub(crate) fn plan_fusion(
    gates: &mut Vec<GateInst>,
    mats_len: &mut usize,
    c: usize,
) -> (Vec<bool>, Vec<Option<usize>>) {
    let n = gates.len();
    // A joint gate (on any number of modes) is a barrier on every mode.
    let touches = |g: &GateInst, m: usize| {
        g.def.form == Form::Joint || g.modes[0] == m || (g.def.form.modes() == 2 && g.modes[1] == m)
    };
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
            // The base's args come first in `args`; the diagonals (Rgate, Kgate) have none.
            domains: base.domains.clone(),
            live,
            span: base.span,
        };
        replaced[b] = Some(gates.len());
        gates.push(fused);
    }
    (absorbed, replaced)
}

/// `prod_t D_t[n]` over the diagonal gates `list` (fused factors), in the order and with the
/// rounding of [`compose_fused`]: the phases of a real core's kernel and of its closed forms.
pub(crate) fn phase_product(gates: &[GateInst], list: &[usize], mats: &[C], n: usize) -> C {
    list.iter()
        .fold(C::new(1.0, 0.0), |acc, &t| acc * mats[gates[t].u + n])
}

/// Writes fused gate `g`'s matrix and derivatives from its components' (already built).
/// `matrix`: the fused matrix itself too (else only the derivative matrices).
pub(crate) fn compose_fused(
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
