//! The compiled circuit behind `cvc.Circuit`: checking a file or source text, the program's
//! declarations, and batched forward passes, Jacobians, vector-Jacobian products and final
//! states on flat float64 arrays, with the GIL released while the executor works.

use crate::arrays::{flat, owned};
use crate::CircuitError;
use cvc::diag::render;
use cvc::exec::{Circuit, CompileOptions, ExecError};
use cvc::ir::noise::{self, LossPer, NoiseModel};
use cvc::ir::program::{ParamInit, Program};
use numpy::{PyArrayDyn, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

fn exec_err(e: ExecError) -> PyErr {
    CircuitError::new_err(e.to_string())
}

/// The executor and what is bound on it. Behind a mutex: calls from several Python threads
/// take turns instead of failing, and none of them holds the GIL while it waits or works.
struct Exec {
    circuit: Circuit,
    /// Free `{parameter}` values (NaN: not given), set on the circuit before the next bind.
    free: Vec<f64>,
    free_set: bool,
    /// The parameter vector last bound, so repeated calls with the same params skip the bind.
    bound: Option<Vec<f64>>,
}

impl Exec {
    /// Sets the free parameters if they changed and binds `params` unless they are bound.
    fn ready(&mut self, params: &[f64]) -> Result<(), String> {
        if !self.free_set {
            let missing: Vec<&str> = self
                .circuit
                .free_names()
                .iter()
                .zip(&self.free)
                .filter(|(_, v)| v.is_nan())
                .map(|(n, _)| n.as_str())
                .collect();
            if !missing.is_empty() {
                return Err(format!(
                    "free parameters not bound (pass bind={{NAME: value}}): {}",
                    missing.join(", ")
                ));
            }
            self.circuit
                .set_free(&self.free)
                .map_err(|e| e.to_string())?;
            self.free_set = true;
            self.bound = None;
        }
        let same = self.bound.as_deref().is_some_and(|b| {
            b.len() == params.len()
                && b.iter()
                    .zip(params)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        });
        if !same {
            self.bound = None;
            self.circuit
                .bind_params(params)
                .map_err(|e| e.to_string())?;
            self.bound = Some(params.to_vec());
        }
        Ok(())
    }
}

/// A program that checked cleanly, compiled for the executor.
#[pyclass(module = "cvc._cvc", frozen)]
pub struct Compiled {
    program: Program,
    exec: Mutex<Exec>,
    modes: usize,
    cutoff: usize,
    mixed: bool,
    n_inputs: usize,
    n_params: usize,
    n_outputs: usize,
}

/// The batch size of a `(B, n)` array whose rows are `n` values each.
fn batch_of(a: &PyReadonlyArrayDyn<'_, f64>, n: usize, what: &str) -> PyResult<usize> {
    match a.shape() {
        [b, m] if *m == n => Ok(*b),
        s => Err(CircuitError::new_err(format!(
            "{what}: expected shape (batch, {n}), got {s:?}"
        ))),
    }
}

/// As [`batch_of`], also taking one row `(n,)`: the batch size and whether it was one row
/// (whose results then drop the batch axis, sparing the caller two reshapes per call).
fn rows_of(a: &PyReadonlyArrayDyn<'_, f64>, n: usize, what: &str) -> PyResult<(usize, bool)> {
    match a.shape() {
        [m] if *m == n => Ok((1, true)),
        _ => Ok((batch_of(a, n, what)?, false)),
    }
}

/// `[b, rest..]`, or `rest` alone for one row.
fn lead(b: usize, single: bool, rest: &[usize]) -> Vec<usize> {
    let mut v = if single { Vec::new() } else { vec![b] };
    v.extend_from_slice(rest);
    v
}

fn vector_of<'a>(
    a: &'a PyReadonlyArrayDyn<'_, f64>,
    n: usize,
    what: &str,
) -> PyResult<std::borrow::Cow<'a, [f64]>> {
    match a.shape() {
        [m] if *m == n => Ok(flat(a)),
        s => Err(CircuitError::new_err(format!(
            "{what}: expected shape ({n},), got {s:?}"
        ))),
    }
}

impl Compiled {
    fn lock(&self) -> MutexGuard<'_, Exec> {
        // A panic inside the executor would be a bug; its state is rebuilt at the next bind.
        self.exec.lock().unwrap_or_else(|p| {
            let mut g = p.into_inner();
            g.bound = None;
            g
        })
    }
}

#[pymethods]
impl Compiled {
    /// Program name (`name` line).
    #[getter]
    fn name(&self) -> String {
        self.program.name.clone()
    }
    #[getter]
    fn modes(&self) -> usize {
        self.modes
    }
    #[getter]
    fn cutoff(&self) -> usize {
        self.cutoff
    }
    #[getter]
    fn mixed(&self) -> bool {
        self.mixed
    }
    #[getter]
    fn input_count(&self) -> usize {
        self.n_inputs
    }
    #[getter]
    fn param_count(&self) -> usize {
        self.n_params
    }
    #[getter]
    fn output_len(&self) -> usize {
        self.n_outputs
    }
    /// `(name, shape)` of each input, in declaration order.
    #[getter]
    fn inputs(&self) -> Vec<(String, Vec<usize>)> {
        self.program
            .inputs
            .iter()
            .map(|i| (i.name.clone(), i.shape.clone()))
            .collect()
    }
    /// `(name, shape, init kind, init arguments)` of each param, in flat order.
    #[getter]
    fn params(&self) -> Vec<(String, Vec<usize>, &'static str, Vec<f64>)> {
        self.program
            .params
            .iter()
            .map(|p| {
                let (kind, args) = match p.init {
                    ParamInit::Zeros => ("zeros", vec![]),
                    ParamInit::Const(v) => ("const", vec![v]),
                    ParamInit::Normal { mean, std } => ("normal", vec![mean, std]),
                    ParamInit::Uniform { low, high } => ("uniform", vec![low, high]),
                };
                (p.name.clone(), p.shape.clone(), kind, args)
            })
            .collect()
    }
    /// `(name, shape, offset, length)` of each output in the flat output vector.
    #[getter]
    fn outputs(&self) -> Vec<(String, Vec<usize>, usize, usize)> {
        self.lock()
            .circuit
            .outputs()
            .iter()
            .map(|o| (o.name.clone(), o.shape.clone(), o.offset, o.len))
            .collect()
    }
    /// Flat parameter names (`name[i]` for arrays).
    #[getter]
    fn param_names(&self) -> Vec<String> {
        self.lock().circuit.param_names().to_vec()
    }
    /// Names of the free `{parameters}`.
    #[getter]
    fn free_names(&self) -> Vec<String> {
        self.lock().circuit.free_names().to_vec()
    }
    /// Per flat param: it feeds the magnitude of an active gate (the L2 penalty's mask).
    #[getter]
    fn active_mask(&self) -> Vec<bool> {
        self.lock().circuit.active_param_mask().to_vec()
    }

    /// Sets the free parameters by name (the others keep their values).
    fn bind_free(&self, values: Vec<(String, f64)>) -> PyResult<()> {
        let mut ex = self.lock();
        for (name, v) in values {
            let i = ex
                .circuit
                .free_names()
                .iter()
                .position(|n| *n == name)
                .ok_or_else(|| {
                    CircuitError::new_err(format!("the program has no free parameter `{{{name}}}`"))
                })?;
            ex.free[i] = v;
        }
        ex.free_set = false;
        Ok(())
    }

    /// The flat parameter vector drawn from each param's `~ init` (as `cvc run --init-seed`).
    fn init_params<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let v = cvc::ir::params::init_params(&self.program, seed);
        let n = v.len();
        owned(py, v, &[n])
    }

    /// The flat parameter vector of a params JSON text (`{"NAME": [...]}` or a checkpoint).
    fn params_from_json<'py>(
        &self,
        py: Python<'py>,
        text: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let v = cvc::ir::params::params_from_json(&self.program, text)
            .map_err(|e| CircuitError::new_err(e.to_string()))?;
        let n = v.len();
        owned(py, v, &[n])
    }

    /// Outputs `(B, O)` for inputs `(B, I)` at params `(P,)`; with `stats`, also per-mode
    /// `(B, M, 5)` = x, p, n, var x, var p and the squared norm `(B,)`; with `shots`, outputs and
    /// mode statistics are estimates from that many outcomes (sample b draws from ChaCha8
    /// seeded with `shot_seed`, stream b).
    #[pyo3(signature = (inputs, params, stats=false, shots=None, shot_seed=0))]
    #[allow(clippy::type_complexity)]
    fn forward<'py>(
        &self,
        py: Python<'py>,
        inputs: PyReadonlyArrayDyn<'py, f64>,
        params: PyReadonlyArrayDyn<'py, f64>,
        stats: bool,
        shots: Option<usize>,
        shot_seed: u64,
    ) -> PyResult<(
        Bound<'py, PyArrayDyn<f64>>,
        Option<Bound<'py, PyArrayDyn<f64>>>,
        Option<Bound<'py, PyArrayDyn<f64>>>,
    )> {
        let (ni, no, m) = (self.n_inputs, self.n_outputs, self.modes);
        let (b, single) = rows_of(&inputs, ni, "inputs")?;
        let x = flat(&inputs);
        let p = vector_of(&params, self.n_params, "params")?;
        let (x, p) = (&*x, &*p);
        let res = py.detach(|| -> Result<_, String> {
            let mut ex = self.lock();
            ex.ready(p)?;
            let mut out = vec![0.0; b * no];
            let mut st = Vec::new();
            let mut norms = Vec::new();
            if !stats && shots.is_none() && ni > 0 {
                ex.circuit
                    .eval_batch(x, &mut out)
                    .map_err(|e| e.to_string())?;
                return Ok((out, st, norms));
            }
            for k in 0..b {
                let o = &mut out[k * no..(k + 1) * no];
                ex.circuit
                    .eval(&x[k * ni..(k + 1) * ni], o)
                    .map_err(|e| e.to_string())?;
                let (mut modes, norm) = if stats {
                    ex.circuit.mode_stats()
                } else {
                    (Vec::new(), 0.0)
                };
                if let Some(n) = shots {
                    let mut rng = ChaCha8Rng::seed_from_u64(shot_seed);
                    if k > 0 {
                        rng.set_stream(k as u64);
                    }
                    ex.circuit
                        .shot_outputs(n, &mut rng, o)
                        .map_err(|e| e.to_string())?;
                    if stats {
                        modes = ex
                            .circuit
                            .shot_mode_stats(n, &mut rng)
                            .map_err(|e| e.to_string())?;
                    }
                }
                if stats {
                    for s in &modes {
                        st.extend_from_slice(&[s.x, s.p, s.n, s.var_x, s.var_p]);
                    }
                    norms.push(norm);
                }
            }
            Ok((out, st, norms))
        });
        let (out, st, norms) = res.map_err(CircuitError::new_err)?;
        let out = owned(py, out, &lead(b, single, &[no]))?;
        if !stats {
            return Ok((out, None, None));
        }
        Ok((
            out,
            Some(owned(py, st, &lead(b, single, &[m, 5]))?),
            Some(owned(py, norms, &lead(b, single, &[]))?),
        ))
    }

    /// Outputs `(B, O)` and Jacobians `d out / d params` `(B, O, P)` (and `d out / d inputs`
    /// `(B, O, I)` with `wrt_inputs`), one reverse pass per output row as `cvc grad`.
    #[pyo3(signature = (inputs, params, wrt_inputs=false))]
    #[allow(clippy::type_complexity)]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        inputs: PyReadonlyArrayDyn<'py, f64>,
        params: PyReadonlyArrayDyn<'py, f64>,
        wrt_inputs: bool,
    ) -> PyResult<(
        Bound<'py, PyArrayDyn<f64>>,
        Bound<'py, PyArrayDyn<f64>>,
        Option<Bound<'py, PyArrayDyn<f64>>>,
    )> {
        let (ni, no, np) = (self.n_inputs, self.n_outputs, self.n_params);
        let b = batch_of(&inputs, ni, "inputs")?;
        let x = flat(&inputs);
        let p = vector_of(&params, np, "params")?;
        let (x, p) = (&*x, &*p);
        let res = py.detach(|| -> Result<_, String> {
            let mut ex = self.lock();
            ex.ready(p)?;
            let mut out = vec![0.0; b * no];
            let mut jac = vec![0.0; b * no * np];
            let mut jin = vec![0.0; if wrt_inputs { b * no * ni } else { 0 }];
            for k in 0..b {
                let ji = wrt_inputs.then(|| &mut jin[k * no * ni..(k + 1) * no * ni]);
                ex.circuit
                    .jacobian(
                        &x[k * ni..(k + 1) * ni],
                        &mut out[k * no..(k + 1) * no],
                        &mut jac[k * no * np..(k + 1) * no * np],
                        ji,
                    )
                    .map_err(|e| e.to_string())?;
            }
            Ok((out, jac, jin))
        });
        let (out, jac, jin) = res.map_err(CircuitError::new_err)?;
        let jin = if wrt_inputs {
            Some(owned(py, jin, &[b, no, ni])?)
        } else {
            None
        };
        Ok((
            owned(py, out, &[b, no])?,
            owned(py, jac, &[b, no, np])?,
            jin,
        ))
    }

    /// Outputs `(B, O)`, the parameter gradient `sum_b cot[b] . d out[b] / d params` `(P,)`
    /// and, with `wrt_inputs`, per-sample input gradients `(B, I)`: one reverse pass each.
    #[pyo3(signature = (inputs, params, cotangents, wrt_inputs=true))]
    #[allow(clippy::type_complexity)]
    fn vjp<'py>(
        &self,
        py: Python<'py>,
        inputs: PyReadonlyArrayDyn<'py, f64>,
        params: PyReadonlyArrayDyn<'py, f64>,
        cotangents: PyReadonlyArrayDyn<'py, f64>,
        wrt_inputs: bool,
    ) -> PyResult<(
        Bound<'py, PyArrayDyn<f64>>,
        Bound<'py, PyArrayDyn<f64>>,
        Option<Bound<'py, PyArrayDyn<f64>>>,
    )> {
        let (ni, no, np) = (self.n_inputs, self.n_outputs, self.n_params);
        let (b, single) = rows_of(&inputs, ni, "inputs")?;
        if rows_of(&cotangents, no, "cotangents")? != (b, single) {
            return Err(CircuitError::new_err(format!(
                "cotangents: expected one row of {no} per input row, got shape {:?}",
                cotangents.shape()
            )));
        }
        let x = flat(&inputs);
        let c = flat(&cotangents);
        let p = vector_of(&params, np, "params")?;
        let (x, c, p) = (&*x, &*c, &*p);
        let res = py.detach(|| -> Result<_, String> {
            let mut ex = self.lock();
            ex.ready(p)?;
            let mut out = vec![0.0; b * no];
            let mut gp = vec![0.0; np];
            let mut gi = vec![0.0; if wrt_inputs { b * ni } else { 0 }];
            if ni > 0 {
                let gi = wrt_inputs.then_some(&mut gi[..]);
                ex.circuit
                    .eval_vjp_batch(x, c, &mut out, &mut gp, gi)
                    .map_err(|e| e.to_string())?;
            } else {
                // Without inputs the batch kernel sees one evaluation; rows are repeats.
                for k in 0..b {
                    ex.circuit
                        .eval_vjp(
                            &[],
                            &c[k * no..(k + 1) * no],
                            &mut out[k * no..(k + 1) * no],
                            &mut gp,
                            wrt_inputs.then_some(&mut [][..]),
                        )
                        .map_err(|e| e.to_string())?;
                }
            }
            Ok((out, gp, gi))
        });
        let (out, gp, gi) = res.map_err(CircuitError::new_err)?;
        let gi = if wrt_inputs {
            Some(owned(py, gi, &lead(b, single, &[ni]))?)
        } else {
            None
        };
        Ok((
            owned(py, out, &lead(b, single, &[no]))?,
            owned(py, gp, &[np])?,
            gi,
        ))
    }

    /// Seconds per call of the Rust work `forward` (`kind="forward"`: `eval_batch`) or `vjp`
    /// (`kind="vjp"`: `eval_vjp_batch` with input gradients) does, timed over `reps` calls
    /// inside Rust: the baseline the Python call's overhead is measured against.
    fn bench_native(
        &self,
        py: Python<'_>,
        kind: &str,
        inputs: PyReadonlyArrayDyn<'_, f64>,
        params: PyReadonlyArrayDyn<'_, f64>,
        reps: usize,
    ) -> PyResult<f64> {
        let (ni, no, np) = (self.n_inputs, self.n_outputs, self.n_params);
        let b = batch_of(&inputs, ni, "inputs")?;
        let x = flat(&inputs);
        let p = vector_of(&params, np, "params")?;
        let (x, p) = (&*x, &*p);
        let vjp = match kind {
            "forward" => false,
            "vjp" => true,
            k => return Err(CircuitError::new_err(format!("unknown kind `{k}`"))),
        };
        let res = py.detach(|| -> Result<f64, String> {
            let mut ex = self.lock();
            ex.ready(p)?;
            let mut out = vec![0.0; b * no];
            let cot = vec![1.0; b * no];
            let mut gp = vec![0.0; np];
            let mut gi = vec![0.0; b * ni];
            let t = std::time::Instant::now();
            for _ in 0..reps {
                if vjp {
                    gp.iter_mut().for_each(|g| *g = 0.0);
                    gi.iter_mut().for_each(|g| *g = 0.0);
                    ex.circuit
                        .eval_vjp_batch(x, &cot, &mut out, &mut gp, Some(&mut gi))
                        .map_err(|e| e.to_string())?;
                } else {
                    ex.circuit
                        .eval_batch(x, &mut out)
                        .map_err(|e| e.to_string())?;
                }
            }
            Ok(t.elapsed().as_secs_f64() / reps.max(1) as f64)
        });
        res.map_err(CircuitError::new_err)
    }

    /// Final states `(B, D)` (complex; `D = cutoff^modes` for a ket, its square for a density
    /// matrix, row-major over the ket axes then the bra axes).
    fn state<'py>(
        &self,
        py: Python<'py>,
        inputs: PyReadonlyArrayDyn<'py, f64>,
        params: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArrayDyn<num_complex::Complex64>>> {
        let (ni, no) = (self.n_inputs, self.n_outputs);
        let b = batch_of(&inputs, ni, "inputs")?;
        let x = flat(&inputs);
        let p = vector_of(&params, self.n_params, "params")?;
        let (x, p) = (&*x, &*p);
        let res = py.detach(|| -> Result<_, String> {
            let mut ex = self.lock();
            ex.ready(p)?;
            let mut out = vec![0.0; no];
            let mut states = Vec::new();
            let mut len = 0;
            for k in 0..b {
                ex.circuit
                    .eval(&x[k * ni..(k + 1) * ni], &mut out)
                    .map_err(|e| e.to_string())?;
                let s = ex.circuit.final_state();
                len = s.len();
                states.extend_from_slice(s);
            }
            Ok((states, len))
        });
        let (states, len) = res.map_err(CircuitError::new_err)?;
        owned(py, states, &[b, len])
    }
}

/// The noise model of the given settings over the defaults, its ranges checked (the message
/// names the setting, as the command line's does).
fn noise_model(
    loss: Option<f64>,
    loss_per: Option<&str>,
    detector_efficiency: Option<f64>,
    thermal_n: Option<f64>,
) -> PyResult<NoiseModel> {
    let mut m = NoiseModel::default();
    if let Some(v) = loss {
        m.loss = v;
    }
    if let Some(p) = loss_per {
        m.loss_per = match p {
            "gate" => LossPer::Gate,
            "layer" => LossPer::Layer,
            p => {
                return Err(CircuitError::new_err(format!(
                    "noise: loss_per = {p:?}: expected \"gate\" or \"layer\""
                )))
            }
        };
    }
    if let Some(v) = detector_efficiency {
        m.detector_efficiency = v;
    }
    if let Some(v) = thermal_n {
        m.thermal_n = v;
    }
    m.validate()
        .map_err(|e| CircuitError::new_err(e.to_string()))?;
    Ok(m)
}

/// Checks a file (`path`) or source text (`source`, named `name` for diagnostics and
/// includes) and, when it has no errors, compiles it. Returns the compiled circuit (or None),
/// every diagnostic as the JSON object `cvc check --format json` prints, and each rendered as
/// `cvc check` prints it (without colour). The noise settings insert the noise model's
/// channels before compiling, as `cvc run --loss --loss-per --detector-efficiency
/// --thermal-n` do (a setting left `None` keeps the model's default).
#[pyfunction]
#[pyo3(signature = (*, path=None, source=None, name=None, dialect=None, cutoff=None,
    max_bytes=1 << 30, mixed=false, max_state_bytes=cvc::sema::lints::DEFAULT_MAX_STATE_BYTES,
    loss=None, loss_per=None, detector_efficiency=None, thermal_n=None, operators=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub fn check(
    py: Python<'_>,
    path: Option<PathBuf>,
    source: Option<String>,
    name: Option<String>,
    dialect: Option<&str>,
    cutoff: Option<usize>,
    max_bytes: usize,
    mixed: bool,
    max_state_bytes: u64,
    loss: Option<f64>,
    loss_per: Option<&str>,
    detector_efficiency: Option<f64>,
    thermal_n: Option<f64>,
    operators: Option<&str>,
) -> PyResult<(Option<Compiled>, Vec<String>, Vec<String>)> {
    let model = noise_model(loss, loss_per, detector_efficiency, thermal_n)?;
    let operators = match operators {
        None => cvc::exec::Operators::Sf,
        Some(o) => cvc::exec::Operators::parse(o).ok_or_else(|| {
            pyo3::exceptions::PyValueError::new_err(format!(
                "operators: unknown `{o}` (expected \"sf\" or \"exact\")"
            ))
        })?,
    };
    let dialect = match dialect {
        None => None,
        Some("cv") => Some(cvc::Dialect::Cv),
        Some("xbb") => Some(cvc::Dialect::Xbb),
        Some(d) => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "unknown dialect `{d}` (expected \"cv\" or \"xbb\")"
            )))
        }
    };
    let opts = cvc::Options {
        dialect,
        max_state_bytes,
    };
    let checked = py.detach(|| match (&path, &source) {
        (Some(p), None) => Ok(cvc::check(p, &opts)),
        (None, Some(text)) => Ok(cvc::check_source(
            name.as_deref().unwrap_or("<source>"),
            text,
            &opts,
        )),
        _ => Err(()),
    });
    let checked = checked.map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err("give exactly one of path= and source=")
    })?;
    let json = checked
        .diagnostics
        .iter()
        .map(|d| render::render_json(d, &checked.sources))
        .collect();
    let text = checked
        .diagnostics
        .iter()
        .map(|d| render::render(d, &checked.sources, false))
        .collect();
    let Some(program) = checked.program else {
        return Ok((None, json, text));
    };
    let program = if model.is_noiseless() {
        program
    } else {
        noise::apply(&program, &model).map_err(|e| CircuitError::new_err(e.to_string()))?
    };
    let copts = CompileOptions {
        cutoff,
        max_bytes,
        mixed,
        operators,
        ..CompileOptions::default()
    };
    let circuit = py
        .detach(|| Circuit::compile(&program, &copts))
        .map_err(exec_err)?;
    let compiled = Compiled {
        modes: circuit.modes(),
        cutoff: circuit.cutoff(),
        mixed: circuit.is_mixed(),
        n_inputs: circuit.input_count(),
        n_params: circuit.param_count(),
        n_outputs: circuit.output_len(),
        exec: Mutex::new(Exec {
            free: vec![f64::NAN; circuit.free_names().len()],
            free_set: false,
            bound: None,
            circuit,
        }),
        program,
    };
    Ok((Some(compiled), json, text))
}
