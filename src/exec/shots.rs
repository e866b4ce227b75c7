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

/// Draws shot estimates from the final state of a circuit's last evaluation.
struct ShotSampler<'a> {
    circuit: &'a Circuit,
    homodyne: HomodyneSampler,
    rho: Vec<C>,
    shots: usize,
}

fn shot_error(why: String) -> ExecError {
    ExecError::BadArgument {
        op: "--shots".into(),
        why,
    }
}

impl<'a> ShotSampler<'a> {
    fn new(circuit: &'a Circuit, shots: usize) -> Result<Self, ExecError> {
        if shots < 2 {
            return Err(shot_error(format!(
                "needs at least 2 shots for a variance, got {shots}"
            )));
        }
        let c = circuit.cutoff();
        Ok(ShotSampler {
            circuit,
            homodyne: HomodyneSampler::new(c, GRID_POINTS),
            rho: vec![C::new(0.0, 0.0); c * c],
            shots,
        })
    }

    /// The reduced density matrix of `mode` of the final state into `self.rho`.
    fn reduce(&mut self, mode: usize) -> Result<(), ExecError> {
        let (m, c) = (self.circuit.modes(), self.circuit.cutoff());
        let state = self.circuit.final_state().to_vec();
        if self.circuit.is_mixed() {
            let dm = DensityMatrix {
                modes: m,
                cutoff: c,
                data: state,
            };
            reduced_dm(&dm, mode, &mut self.rho);
        } else {
            let ket = Ket::from_amps(m, c, state).map_err(|e| shot_error(e.to_string()))?;
            reduced_dm_ket(&ket, mode, &mut self.rho);
        }
        Ok(())
    }

    /// `shots` outcomes of measuring `kind`, as (sample mean, unbiased sample variance).
    fn moments<R: Rng + ?Sized>(
        &mut self,
        kind: ObservableKind,
        rng: &mut R,
    ) -> Result<(f64, f64), ExecError> {
        let c = self.circuit.cutoff();
        let (mode, phi) = match kind {
            ObservableKind::X(m) => (m, Some(0.0)),
            ObservableKind::P(m) => (m, Some(FRAC_PI_2)),
            ObservableKind::Quad(m, phi) => (m, Some(phi)),
            ObservableKind::N(m) => (m, None),
            ObservableKind::Norm => return Err(shot_error("norm() is not measurable".into())),
        };
        self.reduce(mode)?;
        let draws: Vec<f64> = match phi {
            Some(phi) => {
                self.homodyne
                    .prepare(&self.rho, phi)
                    .map_err(|e| shot_error(e.to_string()))?;
                (0..self.shots).map(|_| self.homodyne.draw(rng)).collect()
            }
            None => {
                // Photon counting: P(n) = rho[n][n] / Tr rho (clamped at 0 against round-off).
                let probs: Vec<f64> = (0..c).map(|n| self.rho[n * c + n].re.max(0.0)).collect();
                let total: f64 = probs.iter().sum();
                if total.is_nan() || total <= 0.0 {
                    return Err(shot_error("the state has zero norm".into()));
                }
                (0..self.shots)
                    .map(|_| {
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
                    })
                    .collect()
            }
        };
        let map = self.circuit.obs.maps().of(mode);
        let draws = if map.active {
            through_trailing_channels(draws, phi.is_some(), &map, rng)?
        } else {
            draws
        };
        let n = draws.len() as f64;
        let mean = draws.iter().sum::<f64>() / n;
        let var = draws.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
        Ok((mean, var))
    }

    /// One observable slot's estimate.
    fn slot<R: Rng + ?Sized>(
        &mut self,
        slot: &ObsSlot,
        analytic: f64,
        rng: &mut R,
    ) -> Result<f64, ExecError> {
        if slot.kind == ObservableKind::Norm {
            return Ok(analytic);
        }
        let (mean, var) = self.moments(slot.kind, rng)?;
        Ok(match slot.stat {
            Stat::Mean => mean,
            Stat::Var => var,
        })
    }
}

/// Outcomes of the pure state's mode turned into outcomes after the mode's trailing channels
/// (see [`crate::exec::moments`]): a homodyne outcome `x -> sqrt(T) x + sqrt(b) z`, `z` a
/// standard normal (Box-Muller) and `b = (1 - T)(2 n_th + 1)` composed over the channels; a
/// photon count thinned binomially with the survival probability (pure loss only).
fn through_trailing_channels<R: Rng + ?Sized>(
    draws: Vec<f64>,
    quadrature: bool,
    map: &ModeMap,
    rng: &mut R,
) -> Result<Vec<f64>, ExecError> {
    if quadrature {
        let sd = map.sq_offset.max(0.0).sqrt();
        return Ok(draws
            .into_iter()
            .map(|x| {
                // 1 - u in (0, 1]: the logarithm stays finite.
                let (u1, u2) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
                let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                map.quad_scale * x + sd * z
            })
            .collect());
    }
    if !map.pure {
        return Err(shot_error(
            "photon counting after a trailing ThermalLossChannel is not sampled from moments; \
             compile with moment maps off (CompileOptions::moment_maps)"
                .into(),
        ));
    }
    let p = map.survival();
    Ok(draws
        .into_iter()
        .map(|n| (0..n as usize).filter(|_| rng.random::<f64>() < p).count() as f64)
        .collect())
}

impl Circuit {
    /// The outputs of the last evaluation recomputed with every observable replaced by its
    /// `shots`-outcome estimate (call [`Circuit::eval`] first). Allocates: for reporting.
    pub fn shot_outputs<R: Rng + ?Sized>(
        &mut self,
        shots: usize,
        rng: &mut R,
        out: &mut [f64],
    ) -> Result<(), ExecError> {
        super::circuit::check_len("output slots", self.signature.out_nodes.len(), out.len())?;
        let slots: Vec<ObsSlot> = self.tape.observables().to_vec();
        let analytic = self.work.obs_vals.clone();
        let mut estimates = vec![0.0; slots.len()];
        {
            let mut s = ShotSampler::new(self, shots)?;
            for (i, slot) in slots.iter().enumerate() {
                estimates[i] = s.slot(slot, analytic[i], rng)?;
            }
        }
        let leaves = Leaves {
            inputs: &self.work.input,
            params: &self.work.params,
            free: &self.work.free,
            measured: &[],
            obs: &estimates,
        };
        let mut values = self.work.values.clone();
        self.tape
            .forward_subset(&leaves, &mut values, &self.schedules.outputs);
        for (o, &n) in out.iter_mut().zip(&self.signature.out_nodes) {
            *o = values[n as usize];
        }
        Ok(())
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
                let (x, var_x) = s.moments(ObservableKind::X(m), rng)?;
                let (p, var_p) = s.moments(ObservableKind::P(m), rng)?;
                let (n, _) = s.moments(ObservableKind::N(m), rng)?;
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
