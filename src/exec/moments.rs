//! Trailing loss channels as maps on the pure state's moments: a `LossChannel` or
//! `ThermalLossChannel` after which nothing else acts on its mode is not simulated on a density
//! matrix; the observables of that mode are computed on the state before it and mapped.
//!
//! The maps (hbar = 2, vacuum variance 1). A thermal-loss channel of energy transmissivity `T`
//! and bath occupation `n_th` is the beamsplitter `a -> sqrt(T) a + sqrt(1 - T) e` with the
//! environment mode `e` in the thermal state (Serafini, *Quantum Continuous Variables*, 2017,
//! sec. 5.3; Weedbrook et al., Rev. Mod. Phys. 84, 621 (2012), sec. II.D). In the Heisenberg
//! picture, with `<e> = <e^2> = 0`, `<e^+ e> = n_th`:
//!
//! ```text
//! <x_phi>   -> sqrt(T) <x_phi>
//! <x_phi^2> -> T <x_phi^2> + (1 - T)(2 n_th + 1)     so var -> T var + (1 - T)(2 n_th + 1)
//! <n>       -> T <n> + (1 - T) n_th
//! <n^2>     -> T^2 <n^2> + T (1 - T) <n>             (pure loss, n_th = 0, only)
//! ```
//!
//! On the executor's state, which a cutoff leaves unnormalised, the constants are
//! expectations of the identity and so multiply `Tr rho` (`1 -> Tr rho`, e.g.
//! `<x_phi^2> -> T <x_phi^2> + (1 - T)(2 n_th + 1) Tr rho`). For pure loss these hold exactly
//! on the truncated state too: the Kraus operators only lower
//! the photon number, so the channel maps the cutoff block into itself and `Tr` is preserved;
//! the density-matrix path gives the same numbers to rounding. A thermal bath raises photon
//! numbers, so there the maps give the untruncated channel's moments (the density-matrix
//! path loses what passes the cutoff). `norm()` is left unchanged (pure loss preserves the
//! trace). Channels compose: the maps of successive channels on a mode are composed in time
//! order. The variance of `n` after a thermal bath has no such map here: such a mode keeps
//! its channels on the density matrix.
//!
//! The gradient: every mapped moment is affine in the pure state's moments, so the reverse
//! pass seeds the pure state's observables with the transposed map of the cotangents.
//!
//! Shots ([`crate::exec::shots`]): a homodyne outcome of the lossy mode is
//! `sqrt(T) x + sqrt(1 - T) x_env`, an outcome of the pure state scaled plus an independent
//! Gaussian of variance `(1 - T)(2 n_th + 1)`; a photon count after pure loss is the pure
//! state's count thinned binomially with probability `T`.

use crate::ir::program::{ObservableKind, Program};
use crate::ir::trailing::{trailing_channels, TrailingChannels};

/// The composed map of one mode's trailing channels (identity when it has none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeMap {
    /// `<x_phi> -> quad_scale <x_phi>`.
    pub quad_scale: f64,
    /// `<x_phi^2> -> sq_scale <x_phi^2> + sq_offset` (`sq_scale = quad_scale^2`).
    pub sq_scale: f64,
    pub sq_offset: f64,
    /// `<n> -> n_scale <n> + n_offset`.
    pub n_scale: f64,
    pub n_offset: f64,
    /// `<n^2> -> n2_scale <n^2> + n2_cross <n> + n2_offset` (valid only when `pure`).
    pub n2_scale: f64,
    pub n2_cross: f64,
    pub n2_offset: f64,
    /// Every channel is pure loss (`n_th = 0`): the photon-count maps apply.
    pub pure: bool,
    /// Some channel was folded into this map.
    pub active: bool,
}

impl ModeMap {
    pub const IDENTITY: ModeMap = ModeMap {
        quad_scale: 1.0,
        sq_scale: 1.0,
        sq_offset: 0.0,
        n_scale: 1.0,
        n_offset: 0.0,
        n2_scale: 1.0,
        n2_cross: 0.0,
        n2_offset: 0.0,
        pure: true,
        active: false,
    };

    /// This map followed by the channel `(t, n_th)`.
    pub fn then(self, t: f64, n_th: f64) -> ModeMap {
        let r = 1.0 - t;
        ModeMap {
            quad_scale: self.quad_scale * t.sqrt(),
            sq_scale: self.sq_scale * t,
            sq_offset: t * self.sq_offset + r * (2.0 * n_th + 1.0),
            n_scale: t * self.n_scale,
            n_offset: t * self.n_offset + r * n_th,
            n2_scale: t * t * self.n2_scale,
            n2_cross: t * t * self.n2_cross + t * r * self.n_scale,
            n2_offset: t * t * self.n2_offset + t * r * self.n_offset,
            pure: self.pure && n_th == 0.0,
            active: true,
        }
    }

    /// Probability that a photon of the pure state survives to the detector (pure loss).
    pub fn survival(&self) -> f64 {
        self.n_scale
    }
}

/// The per-mode maps of a circuit's trailing channels.
#[derive(Clone, Debug, PartialEq)]
pub struct MomentMaps {
    pub modes: Vec<ModeMap>,
}

impl MomentMaps {
    pub fn identity(modes: usize) -> MomentMaps {
        MomentMaps {
            modes: vec![ModeMap::IDENTITY; modes],
        }
    }

    pub fn any(&self) -> bool {
        self.modes.iter().any(|m| m.active)
    }

    pub fn of(&self, mode: usize) -> ModeMap {
        self.modes.get(mode).copied().unwrap_or(ModeMap::IDENTITY)
    }
}

/// Splits off the trailing channels of `program` ([`crate::ir::trailing::trailing_channels`]).
/// Returns the program without them and their maps, or `None` when there is none to split
/// off.
pub fn peel(program: &Program) -> Option<(Program, MomentMaps)> {
    let TrailingChannels { peeled, per_mode } = trailing_channels(program);
    if !peeled.iter().any(|&p| p) {
        return None;
    }
    let mut maps = MomentMaps::identity(program.modes.max(1));
    for (m, list) in per_mode.iter().enumerate() {
        for &(t, n_th) in list.iter().rev() {
            maps.modes[m] = maps.modes[m].then(t, n_th);
        }
    }
    let mut rest = program.clone();
    rest.ops = program
        .ops
        .iter()
        .zip(&peeled)
        .filter(|(_, &p)| !p)
        .map(|(o, _)| o.clone())
        .collect();
    Some((rest, maps))
}

/// How one observable term (an operator expectation) is mapped: `scale * e[t] + cross *
/// e[partner] + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TermMap {
    pub scale: f64,
    pub offset: f64,
    /// The term holding `<n>` of the same mode, for `<n^2>`.
    pub partner: Option<(usize, f64)>,
}

impl TermMap {
    pub const IDENTITY: TermMap = TermMap {
        scale: 1.0,
        offset: 0.0,
        partner: None,
    };

    /// The map of the mean (`squared = false`) or square term of `kind` under `map`;
    /// `partner`: the index of the slot's mean term (for the square of `n`).
    pub fn new(kind: ObservableKind, squared: bool, map: &ModeMap, partner: usize) -> TermMap {
        if !map.active {
            return TermMap::IDENTITY;
        }
        match (kind, squared) {
            (ObservableKind::Norm, _) => TermMap::IDENTITY,
            (ObservableKind::N(_), false) => TermMap {
                scale: map.n_scale,
                offset: map.n_offset,
                partner: None,
            },
            (ObservableKind::N(_), true) => TermMap {
                scale: map.n2_scale,
                offset: map.n2_offset,
                partner: Some((partner, map.n2_cross)),
            },
            (_, false) => TermMap {
                scale: map.quad_scale,
                offset: 0.0,
                partner: None,
            },
            (_, true) => TermMap {
                scale: map.sq_scale,
                offset: map.sq_offset,
                partner: None,
            },
        }
    }
}
