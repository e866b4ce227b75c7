//! The executor's view of the operation catalogue: every primitive registered in
//! [`crate::sim::gates::catalogue`] (one [`GateDef`] each, in its own file under `sim/gates/`),
//! plus the executor's own channel superoperators (LossChannel, ThermalLossChannel: the
//! reference simulator applies channels as Kraus maps on density matrices instead,
//! [`crate::sim::dm`]), and the compile-time checks of a gate's arguments.

pub use crate::sim::gates::def::{Builder, ClosedForm, Ctx, EdgeFn, Form, GateDef, GeneratorFn};
use num_complex::Complex64 as C;

/// The operation of this canonical name: a registered primitive or one of [`CHANNELS`].
pub fn lookup(name: &str) -> Option<&'static GateDef> {
    crate::sim::gates::catalogue::lookup(name).or_else(|| CHANNELS.iter().find(|d| d.name == name))
}

/// The channels the executor runs on density matrices, as superoperators.
pub static CHANNELS: &[GateDef] = &[
    GateDef::new("LossChannel", Form::Channel, b_loss),
    GateDef {
        derivatives: false,
        ..GateDef::new("ThermalLossChannel", Form::Channel, b_thermal_loss)
    },
];

/// LossChannel(T): Kraus operators `K_l = sum_n sqrt(C(n, l)) sqrt(T)^(n-l) sqrt(1-T)^l
/// |n-l><n|` (SF's `lossChannel`), as the superoperator
/// `S[(m, m'), (n, n')] = sum_l K_l[m][n] conj(K_l[m'][n'])` on (ket, bra) of one mode, which
/// conserves `m - m' = n - n'`. All entries are real. `dS/dT` from `dK_l/dT`.
fn b_loss(a: &[f64], x: &Ctx, u: &mut [C], mut d: Option<&mut [C]>) {
    let t = a[0];
    let c = x.c;
    let (st, sr) = (t.max(0.0).sqrt(), (1.0 - t).max(0.0).sqrt());
    // k(n, l) = <n-l|K_l|n> and its T-derivative.
    let binom = |n: usize, l: usize| -> f64 {
        let mut b = 1.0;
        for i in 0..l {
            b = b * (n - i) as f64 / (i + 1) as f64;
        }
        b
    };
    let k = |n: usize, l: usize| binom(n, l).sqrt() * st.powi((n - l) as i32) * sr.powi(l as i32);
    let dk = |n: usize, l: usize| {
        let (p, q) = ((n - l) as i32, l as i32);
        let mut v = 0.0;
        // d/dT sqrt(T)^p = p/2 sqrt(T)^(p-2); d/dT sqrt(1-T)^q = -q/2 sqrt(1-T)^(q-2)
        if p > 0 {
            v += 0.5 * p as f64 * st.powi(p - 2) * sr.powi(q);
        }
        if q > 0 {
            v -= 0.5 * q as f64 * st.powi(p) * sr.powi(q - 2);
        }
        binom(n, l).sqrt() * v
    };
    u.fill(C::new(0.0, 0.0));
    if let Some(d) = d.as_deref_mut() {
        d.fill(C::new(0.0, 0.0));
    }
    let table = x.diff;
    for n in 0..c {
        for np in 0..c {
            for l in 0..=n.min(np) {
                let (m, mp) = (n - l, np - l);
                if let Some(i) = table.index(m, mp, n, np) {
                    u[i] += C::new(k(n, l) * k(np, l), 0.0);
                    if let Some(d) = d.as_deref_mut() {
                        d[i] += C::new(dk(n, l) * k(np, l) + k(n, l) * dk(np, l), 0.0);
                    }
                }
            }
        }
    }
}

/// ThermalLossChannel(T, nbar): the superoperator of [`crate::sim::dm::thermal_loss`] (a
/// beamsplitter with a thermal environment mode, traced out) on (ket, bra) of one mode,
/// stored in the `SectorDiff` layout like LossChannel's. Not differentiable: the compiler
/// refuses live arguments ([`check_arguments`]), so no derivative is ever asked for.
fn b_thermal_loss(a: &[f64], x: &Ctx, u: &mut [C], d: Option<&mut [C]>) {
    let c = x.c;
    match crate::sim::dm::thermal_loss_superoperator(a[0], a[1], c) {
        Ok(s) => {
            u.fill(C::new(0.0, 0.0));
            for m in 0..c {
                for mp in 0..c {
                    for n in 0..c {
                        for np in 0..c {
                            if let Some(i) = x.diff.index(m, mp, n, np) {
                                u[i] = C::new(s[((m * c + mp) * c + n) * c + np], 0.0);
                            }
                        }
                    }
                }
            }
        }
        // A free parameter bound out of range: the state becomes NaN, never a panic.
        Err(_) => u.fill(C::new(f64::NAN, 0.0)),
    }
    if let Some(d) = d {
        d.fill(C::new(0.0, 0.0));
    }
}

/// Compile-time checks of one gate instance's arguments (`ids`, tape nodes in the order of
/// the gate table's parameters; `live`: some depends on a param or input): constant arguments
/// must lie in their parameter's domain (the gate table's, in lowering's words), and a gate
/// whose builder makes no derivative ([`GateDef::derivatives`]: ThermalLossChannel) takes no
/// live ones.
pub(crate) fn check_arguments(
    def: &GateDef,
    tape: &crate::ir::tape::Tape,
    ids: &[crate::ir::tape::NodeId],
    live: bool,
) -> Result<(), crate::exec::ExecError> {
    use crate::ir::tape::Node;
    if live && !def.derivatives {
        return Err(crate::exec::ExecError::Unsupported {
            op: def.name.to_string(),
            why: "its derivatives are not implemented: give it constant arguments (not params \
                  or inputs)"
                .to_string(),
        });
    }
    // Internal gates (Passive2, joint gates) have no row, hence no domains.
    let Some(spec) = crate::sema::gates::lookup(def.name) else {
        return Ok(());
    };
    for (param, &id) in spec.params.iter().zip(ids) {
        if let Node::Const(b) = tape.node(id) {
            if let Some(why) = param.domain.check_real(param.name, f64::from_bits(b), None) {
                return Err(crate::exec::ExecError::BadArgument {
                    op: def.name.to_string(),
                    why,
                });
            }
        }
    }
    Ok(())
}
