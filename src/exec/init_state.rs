//! The initial state: constant preparations (Vacuum, Fock, Catstate, Thermal, Ket,
//! DensityMatrix) as per-mode states, and their product as a ket or a density matrix.

use crate::exec::decompose::{array_arg, value_f64};
use crate::exec::kernel::Geometry;
use crate::exec::ExecError;
use crate::ir::program::{Arg, Value};
use num_complex::Complex64 as C;

/// The initial state of one mode.
#[derive(Clone, Debug)]
pub(crate) enum ModeInit {
    Ket(Vec<C>),
    Rho(Vec<C>),
}

pub(crate) fn basis(n: usize, c: usize) -> Vec<C> {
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
pub(crate) fn constant_preparation(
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
            // SF's `Fock(n=0)`: `Fock | 0` is the vacuum.
            let given = op
                .args
                .first()
                .or_else(|| op.kwargs.iter().find(|(k, _)| k == "n").map(|(_, v)| v));
            let n = match given {
                None => 0,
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
pub(crate) fn product_state(init: &[ModeInit], c: usize, mixed: bool) -> Vec<C> {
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
