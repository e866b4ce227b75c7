//! Fock-space states: the pure [`Ket`] and the mixed [`DensityMatrix`], with the size guard.

use super::SimError;
use num_complex::Complex64 as C;

/// Default memory limit for one state's amplitudes: 1 GiB.
pub const DEFAULT_MAX_BYTES: usize = 1 << 30;

/// Number of amplitudes `cutoff^axes`, refused with [`SimError::TooLarge`] (before anything is
/// allocated) when it overflows or its `Complex64` storage would exceed `max_bytes`.
pub fn checked_len(axes: usize, cutoff: usize, max_bytes: usize) -> Result<usize, SimError> {
    if cutoff == 0 {
        return Err(SimError::BadCutoff(cutoff));
    }
    let mut n: usize = 1;
    for _ in 0..axes {
        n = n.checked_mul(cutoff).ok_or(SimError::TooLarge {
            axes,
            cutoff,
            max_bytes,
        })?;
    }
    match n.checked_mul(std::mem::size_of::<C>()) {
        Some(b) if b <= max_bytes => Ok(n),
        _ => Err(SimError::TooLarge {
            axes,
            cutoff,
            max_bytes,
        }),
    }
}

/// A pure state of `modes` modes truncated at `cutoff` photons per mode (n < cutoff).
///
/// `amps[n0 * c^(M-1) + n1 * c^(M-2) + ... + n_{M-1}]` = <n0 n1 ... |psi> (row-major, mode 0
/// slowest — the layout of Strawberry Fields' `state.ket().reshape(-1)`). Not normalised:
/// truncation loses norm and nothing renormalises (as in SF 0.23).
#[derive(Clone, Debug, PartialEq)]
pub struct Ket {
    pub modes: usize,
    pub cutoff: usize,
    pub amps: Vec<C>,
}

impl Ket {
    /// The vacuum |0...0>, with the default size limit.
    pub fn vacuum(modes: usize, cutoff: usize) -> Result<Self, SimError> {
        Self::vacuum_limited(modes, cutoff, DEFAULT_MAX_BYTES)
    }

    /// The vacuum, refusing states larger than `max_bytes`.
    pub fn vacuum_limited(modes: usize, cutoff: usize, max_bytes: usize) -> Result<Self, SimError> {
        let n = checked_len(modes, cutoff, max_bytes)?;
        let mut amps = vec![C::new(0.0, 0.0); n];
        amps[0] = C::new(1.0, 0.0);
        Ok(Ket {
            modes,
            cutoff,
            amps,
        })
    }

    /// A ket from given amplitudes (length must be `cutoff^modes`).
    pub fn from_amps(modes: usize, cutoff: usize, amps: Vec<C>) -> Result<Self, SimError> {
        let n = checked_len(modes, cutoff, usize::MAX)?;
        if amps.len() != n {
            return Err(SimError::Shape(format!(
                "ket of {modes} modes at cutoff {cutoff} needs {n} amplitudes, got {}",
                amps.len()
            )));
        }
        Ok(Ket {
            modes,
            cutoff,
            amps,
        })
    }

    /// <psi|psi> (the trace SF reports; < 1 when truncation lost norm).
    pub fn norm_sqr(&self) -> f64 {
        self.amps.iter().map(|a| a.norm_sqr()).sum()
    }

    /// Stride of `mode` in `amps`: `cutoff^(modes-1-mode)`.
    pub fn stride(&self, mode: usize) -> usize {
        self.cutoff.pow((self.modes - 1 - mode) as u32)
    }

    /// |psi><psi| as a density matrix.
    pub fn to_dm(&self) -> Result<DensityMatrix, SimError> {
        let n = self.amps.len();
        checked_len(2 * self.modes, self.cutoff, DEFAULT_MAX_BYTES)?;
        let mut data = vec![C::new(0.0, 0.0); n * n];
        for i in 0..n {
            let a = self.amps[i];
            let row = &mut data[i * n..(i + 1) * n];
            for (r, b) in row.iter_mut().zip(&self.amps) {
                *r = a * b.conj();
            }
        }
        Ok(DensityMatrix {
            modes: self.modes,
            cutoff: self.cutoff,
            data,
        })
    }
}

/// A mixed state: `data[i * c^M + j]` = <i|rho|j> with i, j ket indices in the [`Ket`] layout.
/// Equivalently a tensor of 2M axes (row modes 0..M, then column modes M..2M), so every
/// one- and two-mode routine of `apply` acts on it: U on axis k from the left, conj(U) on axis
/// M+k for the right factor U^H.
#[derive(Clone, Debug, PartialEq)]
pub struct DensityMatrix {
    pub modes: usize,
    pub cutoff: usize,
    pub data: Vec<C>,
}

impl DensityMatrix {
    /// |0..0><0..0| with the default size limit.
    pub fn vacuum(modes: usize, cutoff: usize) -> Result<Self, SimError> {
        Self::vacuum_limited(modes, cutoff, DEFAULT_MAX_BYTES)
    }

    /// |0..0><0..0|, refusing states larger than `max_bytes`.
    pub fn vacuum_limited(modes: usize, cutoff: usize, max_bytes: usize) -> Result<Self, SimError> {
        let n = checked_len(2 * modes, cutoff, max_bytes)?;
        let mut data = vec![C::new(0.0, 0.0); n];
        data[0] = C::new(1.0, 0.0);
        Ok(DensityMatrix {
            modes,
            cutoff,
            data,
        })
    }

    /// Side length `cutoff^modes`.
    pub fn dim(&self) -> usize {
        self.cutoff.pow(self.modes as u32)
    }

    /// Tr(rho) (real part; the imaginary part vanishes for a Hermitian rho).
    pub fn trace(&self) -> f64 {
        let n = self.dim();
        (0..n).map(|i| self.data[i * n + i].re).sum()
    }
}
