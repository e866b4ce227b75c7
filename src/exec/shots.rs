//! Finite-shot estimates (`cvc run --shots N`): every observable of a circuit replaced by the
//! statistic of N simulated measurement outcomes on the final state, as a photonic chip would
//! report it, from a seeded generator.
//!
//! Quadratures `x`, `p`, `x_phi` are homodyne outcomes drawn from the exact marginal density of
//! the mode's reduced state (`sim::sample`); `N(m)` is photon counting, drawn from the
//! diagonal of the reduced state. Outcomes come from the *normalised* truncated state (a chip
//! has no truncation), so an estimate converges to `<O> / Tr rho`, which is the analytic value
//! whenever the cutoff loses no norm. `mean` is the sample mean, `var` the unbiased sample
//! variance (`1 / (N - 1)`). `norm()` cannot be measured and stays analytic. Each observable
//! gets its own N shots (a chip measures one quadrature per run).

use super::circuit::{Circuit, ModeStats};
use super::moments::ModeMap;
use super::ExecError;
use crate::ir::program::{ObservableKind, Stat};
use crate::ir::tape::{Leaves, ObsSlot};
use crate::sim::observe::{reduced_dm, reduced_dm_ket};
use crate::sim::sample::HomodyneSampler;
use crate::sim::{DensityMatrix, Ket};
use num_complex::Complex64 as C;
use rand::{Rng, RngExt};
use std::f64::consts::FRAC_PI_2;

/// Grid points of the homodyne sampler's cumulative distribution.
const GRID_POINTS: usize = 4096;

/// Grid points of a [`ShotSampler::for_training`] sampler, over `|x| <= 2 sqrt(2 c) + 4`
/// ([`HomodyneSampler::with_margin`]): a policy samples every output on every step, so the
/// grid is 16x coarser than `cvc run`'s (spacing 0.12 at cutoff 16). Outcomes are uniform
/// inside a cell whose mass is the trapezoid rule of the density, so their mean is the
/// trapezoid rule of `x p(x)`: exact to rounding for this smooth, band-limited density (its
/// shortest half-period at cutoff 16 is about 0.4), and the estimator of a quadrature mean is
/// unbiased. The uniform cells add `dx^2 / 12` (1.2e-3 at cutoff 16) to an outcome's variance,
/// so a `var()` output's estimate is biased by that much.
pub const TRAINING_GRID_POINTS: usize = 256;
/// The grid margin beyond `2 sqrt(2 c)` of a training sampler.
const TRAINING_GRID_MARGIN: f64 = 4.0;

/// Draws shot estimates from the final state of a circuit's last evaluation; built once and
/// reused (a policy keeps one), it allocates nothing per estimate.
pub struct ShotSampler {
    homodyne: HomodyneSampler,
    rho: Vec<C>,
    /// A copy of the final state (the reduced-state routines take a `Ket`/`DensityMatrix`).
    state: Vec<C>,
    draws: Vec<f64>,
    estimates: Vec<f64>,
    values: Vec<f64>,
    shots: usize,
}

fn shot_error(why: String) -> ExecError {
    ExecError::BadArgument {
        op: "--shots".into(),
        why,
    }
}

impl ShotSampler {
    /// A sampler of `shots` outcomes per observable for `circuit`'s cutoff (`cvc run`'s grid).
    pub fn new(circuit: &Circuit, shots: usize) -> Result<Self, ExecError> {
        let h = HomodyneSampler::new(circuit.cutoff(), GRID_POINTS);
        Self::with_homodyne(circuit, shots, h)
    }

    /// The same on the [`TRAINING_GRID_POINTS`] grid.
    pub fn for_training(circuit: &Circuit, shots: usize) -> Result<Self, ExecError> {
        let h = HomodyneSampler::with_margin(
            circuit.cutoff(),
            TRAINING_GRID_POINTS,
            TRAINING_GRID_MARGIN,
        );
        Self::with_homodyne(circuit, shots, h)
    }

    fn with_homodyne(
        circuit: &Circuit,
        shots: usize,
        homodyne: HomodyneSampler,
    ) -> Result<Self, ExecError> {
        if shots < 2 {
            return Err(shot_error(format!(
                "needs at least 2 shots for a variance, got {shots}"
            )));
        }
        let c = circuit.cutoff();
        Ok(ShotSampler {
            homodyne,
            rho: vec![C::new(0.0, 0.0); c * c],
            state: Vec::new(),
            draws: Vec::new(),
            estimates: Vec::new(),
            values: Vec::new(),
            shots,
        })
    }

    /// Outcomes per observable.
    pub fn shots(&self) -> usize {
        self.shots
    }

    /// The reduced density matrix of `mode` of the final state into `self.rho`.
    fn reduce(&mut self, circuit: &Circuit, mode: usize) -> Result<(), ExecError> {
        let (m, c) = (circuit.modes(), circuit.cutoff());
        self.state.clear();
        self.state.extend_from_slice(circuit.final_state());
        let data = std::mem::take(&mut self.state);
        if circuit.is_mixed() {
            let dm = DensityMatrix {
                modes: m,
                cutoff: c,
                data,
            };
            reduced_dm(&dm, mode, &mut self.rho);
            self.state = dm.data;
        } else {
            let ket = Ket::from_amps(m, c, data).map_err(|e| shot_error(e.to_string()))?;
            reduced_dm_ket(&ket, mode, &mut self.rho);
            self.state = ket.amps;
        }
        Ok(())
    }

    /// `shots` outcomes of measuring `kind`, as (sample mean, unbiased sample variance).
    fn moments<R: Rng + ?Sized>(
        &mut self,
        circuit: &Circuit,
        kind: ObservableKind,
        rng: &mut R,
    ) -> Result<(f64, f64), ExecError> {
        let c = circuit.cutoff();
        let (mode, phi) = match kind {
            ObservableKind::X(m) => (m, Some(0.0)),
            ObservableKind::P(m) => (m, Some(FRAC_PI_2)),
            ObservableKind::Quad(m, phi) => (m, Some(phi)),
            ObservableKind::N(m) => (m, None),
            ObservableKind::Norm => return Err(shot_error("norm() is not measurable".into())),
        };
        self.reduce(circuit, mode)?;
        self.draws.clear();
        match phi {
            Some(phi) => {
                self.homodyne
                    .prepare(&self.rho, phi)
                    .map_err(|e| shot_error(e.to_string()))?;
                let h = &self.homodyne;
                self.draws.extend((0..self.shots).map(|_| h.draw(rng)));
            }
            None => {
                // Photon counting: P(n) = rho[n][n] / Tr rho (clamped at 0 against round-off).
                let probs: Vec<f64> = (0..c).map(|n| self.rho[n * c + n].re.max(0.0)).collect();
                let total: f64 = probs.iter().sum();
                if total.is_nan() || total <= 0.0 {
                    return Err(shot_error("the state has zero norm".into()));
                }
                self.draws.extend((0..self.shots).map(|_| {
                    let mut u = rng.random::<f64>() * total;
                    let mut k = c - 1;
                    for (n, p) in probs.iter().enumerate() {
                        if u < *p {
                            k = n;
                            break;
                        }
                        u -= p;
                    }
                    k as f64
                }));
            }
        }
        let map = circuit.obs.maps().of(mode);
        if map.active {
            through_trailing_channels(&mut self.draws, phi.is_some(), &map, rng)?;
        }
        let draws = &self.draws;
        let n = draws.len() as f64;
        let mean = draws.iter().sum::<f64>() / n;
        let var = draws.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
        Ok((mean, var))
    }

    /// One observable slot's estimate.
    fn slot<R: Rng + ?Sized>(
        &mut self,
        circuit: &Circuit,
        slot: &ObsSlot,
        analytic: f64,
        rng: &mut R,
    ) -> Result<f64, ExecError> {
        if slot.kind == ObservableKind::Norm {
            return Ok(analytic);
        }
        let (mean, var) = self.moments(circuit, slot.kind, rng)?;
        Ok(match slot.stat {
            Stat::Mean => mean,
            Stat::Var => var,
        })
    }

    /// The outputs of `circuit`'s last evaluation recomputed with every observable replaced
    /// by its estimate from `shots` outcomes (call [`Circuit::eval`] or
    /// [`Circuit::eval_for_vjp`] first), observables in the tape's order, each from its own
    /// outcomes drawn from `rng`.
    pub fn outputs<R: Rng + ?Sized>(
        &mut self,
        circuit: &Circuit,
        rng: &mut R,
        out: &mut [f64],
    ) -> Result<(), ExecError> {
        super::circuit::check_len("output slots", circuit.signature.out_nodes.len(), out.len())?;
        let slots = circuit.tape.observables();
        let mut estimates = std::mem::take(&mut self.estimates);
        estimates.clear();
        for (i, slot) in slots.iter().enumerate() {
            match self.slot(circuit, slot, circuit.work.obs_vals[i], rng) {
                Ok(v) => estimates.push(v),
                Err(e) => {
                    self.estimates = estimates;
                    return Err(e);
                }
            }
        }
        self.estimates = estimates;
        let leaves = Leaves {
            inputs: &circuit.work.input,
            params: &circuit.work.params,
            free: &circuit.work.free,
            measured: &[],
            obs: &self.estimates,
        };
        self.values.clear();
        self.values.extend_from_slice(&circuit.work.values);
        circuit
            .tape
            .forward_subset(&leaves, &mut self.values, &circuit.schedules.outputs);
        for (o, &n) in out.iter_mut().zip(&circuit.signature.out_nodes) {
            *o = self.values[n as usize];
        }
        Ok(())
    }
}

/// Outcomes of the pure state's mode turned into outcomes after the mode's trailing channels
/// (see [`crate::exec::moments`]): a homodyne outcome `x -> sqrt(T) x + sqrt(b) z`, `z` a
/// standard normal (Box-Muller) and `b = (1 - T)(2 n_th + 1)` composed over the channels; a
/// photon count thinned binomially with the survival probability (pure loss only).
fn through_trailing_channels<R: Rng + ?Sized>(
    draws: &mut [f64],
    quadrature: bool,
    map: &ModeMap,
    rng: &mut R,
) -> Result<(), ExecError> {
    if quadrature {
        let sd = map.sq_offset.max(0.0).sqrt();
        for x in draws.iter_mut() {
            // 1 - u in (0, 1]: the logarithm stays finite.
            let (u1, u2) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
            let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            *x = map.quad_scale * *x + sd * z;
        }
        return Ok(());
    }
    if !map.pure {
        return Err(shot_error(
            "photon counting after a trailing ThermalLossChannel is not sampled from moments; \
             compile with moment maps off (CompileOptions::moment_maps)"
                .into(),
        ));
    }
    let p = map.survival();
    for n in draws.iter_mut() {
        *n = (0..*n as usize).filter(|_| rng.random::<f64>() < p).count() as f64;
    }
    Ok(())
}

impl Circuit {
    /// The outputs of the last evaluation recomputed with every observable replaced by its
    /// `shots`-outcome estimate (call [`Circuit::eval`] first). Allocates: for reporting (a
    /// loop keeps a [`ShotSampler`]).
    pub fn shot_outputs<R: Rng + ?Sized>(
        &mut self,
        shots: usize,
        rng: &mut R,
        out: &mut [f64],
    ) -> Result<(), ExecError> {
        ShotSampler::new(self, shots)?.outputs(self, rng, out)
    }

    /// Per-mode `x`, `p`, `n` means and `x`, `p` variances of the last evaluation's final
    /// state, each from `shots` outcomes.
    pub fn shot_mode_stats<R: Rng + ?Sized>(
        &self,
        shots: usize,
        rng: &mut R,
    ) -> Result<Vec<ModeStats>, ExecError> {
        let mut s = ShotSampler::new(self, shots)?;
        (0..self.modes())
            .map(|m| {
                let (x, var_x) = s.moments(self, ObservableKind::X(m), rng)?;
                let (p, var_p) = s.moments(self, ObservableKind::P(m), rng)?;
                let (n, _) = s.moments(self, ObservableKind::N(m), rng)?;
                Ok(ModeStats {
                    x,
                    p,
                    n,
                    var_x,
                    var_p,
                })
            })
            .collect()
    }
}
