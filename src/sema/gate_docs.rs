//! What each row of the gate table means, for people (hover in the language server, docs):
//! its Strawberry Fields convention and the meaning of each parameter. Keyed by the table's
//! canonical names; a test keeps the two in step (every row, every parameter, nothing else).

use super::gates::{self, GateSpec};

/// The reading of one operation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GateDoc {
    /// Canonical name, as in the gate table.
    pub name: &'static str,
    /// The operator or action in Strawberry Fields' convention (hbar = 2).
    pub convention: &'static str,
    /// Each parameter of the table row, by name, with its meaning.
    pub params: &'static [(&'static str, &'static str)],
}

const R_DISP: (&str, &str) = ("r", "displacement magnitude |alpha|");
const PHI_DISP: (&str, &str) = ("phi", "displacement phase arg(alpha)");
const R_SQ: (&str, &str) = ("r", "squeezing magnitude |z|");
const PHI_SQ: (&str, &str) = ("phi", "squeezing phase arg(z)");
const TOL: (&str, &str) = ("tol", "numerical tolerance of the decomposition");
const SELECT_N: (&str, &str) = (
    "select",
    "post-selected photon number per mode (None: sample)",
);

static DOCS: &[GateDoc] = &[
    GateDoc {
        name: "Dgate",
        convention: "D(alpha) = exp(alpha a^dagger - alpha* a), alpha = r e^{i phi}",
        params: &[R_DISP, PHI_DISP],
    },
    GateDoc {
        name: "Xgate",
        convention: "X(x) = exp(-i x p / hbar) = D(x / sqrt(2 hbar)): position displacement",
        params: &[("x", "shift of the x quadrature")],
    },
    GateDoc {
        name: "Zgate",
        convention: "Z(p) = exp(i p x / hbar) = D(i p / sqrt(2 hbar)): momentum displacement",
        params: &[("p", "shift of the p quadrature")],
    },
    GateDoc {
        name: "Sgate",
        convention: "S(z) = exp((z* a^2 - z a^dagger^2) / 2), z = r e^{i phi}",
        params: &[R_SQ, PHI_SQ],
    },
    GateDoc {
        name: "Pgate",
        convention: "P(s) = exp(i s x^2 / (2 hbar)): quadratic phase",
        params: &[("s", "quadratic phase strength")],
    },
    GateDoc {
        name: "Vgate",
        convention: "V(gamma) = exp(i gamma x^3 / (3 hbar)): cubic phase (non-Gaussian)",
        params: &[("gamma", "cubic phase strength")],
    },
    GateDoc {
        name: "Kgate",
        convention: "K(kappa) = exp(i kappa n^2): Kerr interaction (non-Gaussian)",
        params: &[("kappa", "Kerr strength")],
    },
    GateDoc {
        name: "Rgate",
        convention: "R(theta) = exp(i theta n): phase rotation",
        params: &[("theta", "rotation angle")],
    },
    GateDoc {
        name: "BSgate",
        convention: "BS(theta, phi) = exp(theta (e^{i phi} a b^dagger - e^{-i phi} a^dagger b)); \
                     transmissivity cos^2(theta)",
        params: &[
            ("theta", "transmission angle (pi/4: 50:50)"),
            ("phi", "phase angle of the reflection"),
        ],
    },
    GateDoc {
        name: "MZgate",
        convention: "Mach-Zehnder interferometer: R(phi_ex) on the first mode, then \
                     BS(pi/4, pi/2), R(phi_in), BS(pi/4, pi/2)",
        params: &[("phi_in", "internal phase"), ("phi_ex", "external phase")],
    },
    GateDoc {
        name: "sMZgate",
        convention: "symmetric Mach-Zehnder interferometer (phases split over both arms)",
        params: &[("phi_in", "internal phase"), ("phi_ex", "external phase")],
    },
    GateDoc {
        name: "S2gate",
        convention:
            "S2(z) = exp(z* a b - z a^dagger b^dagger), z = r e^{i phi}: two-mode squeezing",
        params: &[R_SQ, PHI_SQ],
    },
    GateDoc {
        name: "CXgate",
        convention: "CX(s) = exp(-i s x1 p2 / hbar): controlled addition",
        params: &[("s", "addition strength")],
    },
    GateDoc {
        name: "CZgate",
        convention: "CZ(s) = exp(i s x1 x2 / hbar): controlled phase",
        params: &[("s", "phase strength")],
    },
    GateDoc {
        name: "CKgate",
        convention: "CK(kappa) = exp(i kappa n1 n2): cross-Kerr interaction (non-Gaussian)",
        params: &[("kappa", "cross-Kerr strength")],
    },
    GateDoc {
        name: "Fouriergate",
        convention: "F = R(pi/2): the Fourier transform of the quadratures (x -> -p, p -> x)",
        params: &[],
    },
    GateDoc {
        name: "Ggate",
        convention: "general Gaussian gate: symplectic S, then displacement d",
        params: &[
            ("S", "symplectic matrix (2N x 2N)"),
            ("d", "displacement vector of the quadratures"),
        ],
    },
    GateDoc {
        name: "Vacuum",
        convention: "prepares the vacuum |0>",
        params: &[],
    },
    GateDoc {
        name: "Coherent",
        convention: "prepares the coherent state |alpha>, alpha = r e^{i phi}",
        params: &[R_DISP, PHI_DISP],
    },
    GateDoc {
        name: "Squeezed",
        convention: "prepares the squeezed vacuum S(z)|0>, z = r e^{i p}",
        params: &[R_SQ, ("p", "squeezing phase arg(z)")],
    },
    GateDoc {
        name: "DisplacedSqueezed",
        convention: "prepares D(alpha) S(z)|0>, alpha = r_d e^{i phi_d}, z = r_s e^{i phi_s}",
        params: &[
            ("r_d", "displacement magnitude"),
            ("phi_d", "displacement phase"),
            ("r_s", "squeezing magnitude"),
            ("phi_s", "squeezing phase"),
        ],
    },
    GateDoc {
        name: "Thermal",
        convention: "prepares the thermal state of mean photon number n (mixed)",
        params: &[("n", "mean photon number")],
    },
    GateDoc {
        name: "Fock",
        convention: "prepares the Fock state |n>",
        params: &[("n", "photon number")],
    },
    GateDoc {
        name: "Catstate",
        convention:
            "prepares N (|alpha> + e^{i theta} |-alpha>), alpha = a e^{i phi}, theta = p pi",
        params: &[
            ("a", "displacement magnitude"),
            ("phi", "displacement phase"),
            ("p", "parity: 0 even, 1 odd"),
            (
                "representation",
                "\"complex\" or \"real\" (bosonic backend)",
            ),
            ("ampl_cutoff", "amplitude cutoff of the real representation"),
            ("D", "quality factor of the real representation"),
        ],
    },
    GateDoc {
        name: "GKP",
        convention:
            "prepares a finite-energy GKP qubit state cos(theta/2)|0> + e^{i phi} sin(theta/2)|1>",
        params: &[
            ("state", "[theta, phi] of the qubit ([0, 0] when None)"),
            ("epsilon", "finite-energy damping"),
            ("ampl_cutoff", "amplitude cutoff"),
            ("representation", "\"real\" or \"complex\""),
            ("shape", "lattice: \"square\" or \"rectangular\""),
        ],
    },
    GateDoc {
        name: "Ket",
        convention: "prepares the given state vector in the Fock basis",
        params: &[("state", "ket amplitudes (cutoff^N entries)")],
    },
    GateDoc {
        name: "DensityMatrix",
        convention: "prepares the given density matrix in the Fock basis",
        params: &[("state", "density matrix")],
    },
    GateDoc {
        name: "Bosonic",
        convention: "prepares a linear combination of Gaussians in phase space",
        params: &[
            ("weights", "weights of the Gaussians"),
            ("means", "their means"),
            ("covs", "their covariance matrices"),
        ],
    },
    GateDoc {
        name: "Gaussian",
        convention: "prepares the Gaussian state of covariance V and means r",
        params: &[
            ("V", "covariance matrix (2N x 2N, hbar = 2)"),
            ("r", "vector of means (zeros when None)"),
            (
                "decomp",
                "decompose into thermal states and a Gaussian transform",
            ),
            TOL,
        ],
    },
    GateDoc {
        name: "LossChannel",
        convention: "pure loss: a -> sqrt(T) a + sqrt(1 - T) vacuum",
        params: &[("T", "transmissivity, 0 <= T <= 1")],
    },
    GateDoc {
        name: "ThermalLossChannel",
        convention: "loss into a thermal bath: a -> sqrt(T) a + sqrt(1 - T) thermal(nbar)",
        params: &[
            ("T", "transmissivity, 0 <= T <= 1"),
            ("nbar", "mean photon number of the bath"),
        ],
    },
    GateDoc {
        name: "MSgate",
        convention: "measurement-based squeezing S(z) with an ancilla, z = r e^{i phi}",
        params: &[
            R_SQ,
            PHI_SQ,
            ("r_anc", "squeezing of the ancilla"),
            ("eta_anc", "detection efficiency of the ancilla"),
            ("avg", "apply the average map (True) or one sampled outcome"),
        ],
    },
    GateDoc {
        name: "PassiveChannel",
        convention: "passive linear-optical channel a -> T a",
        params: &[("T", "transfer matrix (real or complex)")],
    },
    GateDoc {
        name: "MeasureFock",
        convention: "photon-number measurement; the result on mode N is qN",
        params: &[SELECT_N, ("dark_counts", "expected dark counts per mode")],
    },
    GateDoc {
        name: "MeasureThreshold",
        convention: "threshold (click / no click) measurement",
        params: &[SELECT_N],
    },
    GateDoc {
        name: "MeasureHomodyne",
        convention: "homodyne measurement of x_phi = cos(phi) x + sin(phi) p",
        params: &[
            ("phi", "quadrature angle"),
            ("select", "post-selected value (None: sample)"),
        ],
    },
    GateDoc {
        name: "MeasureX",
        convention: "homodyne measurement of x: MeasureHomodyne(phi=0)",
        params: &[],
    },
    GateDoc {
        name: "MeasureP",
        convention: "homodyne measurement of p: MeasureHomodyne(phi=pi/2)",
        params: &[],
    },
    GateDoc {
        name: "MeasureHeterodyne",
        convention: "heterodyne measurement (samples the Husimi Q function)",
        params: &[("select", "post-selected complex value (None: sample)")],
    },
    GateDoc {
        name: "Interferometer",
        convention: "the unitary U on U.shape[0] modes, decomposed into a beamsplitter mesh",
        params: &[
            ("U", "unitary matrix"),
            ("mesh", "\"rectangular\", \"triangular\", ..."),
            ("drop_identity", "leave out gates equal to the identity"),
            TOL,
        ],
    },
    GateDoc {
        name: "GraphEmbed",
        convention: "embeds a symmetric adjacency matrix A into squeezers and an interferometer",
        params: &[
            ("A", "symmetric adjacency matrix"),
            ("mean_photon_per_mode", "mean photon number per mode"),
            ("make_traceless", "shift A to be traceless first"),
            TOL,
        ],
    },
    GateDoc {
        name: "BipartiteGraphEmbed",
        convention: "embeds a bipartite graph into squeezers and interferometers on 2n modes",
        params: &[
            (
                "A",
                "adjacency matrix (edges=True: the n x n biadjacency block)",
            ),
            ("mean_photon_per_mode", "mean photon number per mode"),
            ("edges", "A is the biadjacency block"),
            ("drop_identity", "leave out gates equal to the identity"),
            TOL,
        ],
    },
    GateDoc {
        name: "GaussianTransform",
        convention: "the symplectic S on S.shape[0] / 2 modes (Bloch-Messiah decomposition)",
        params: &[
            ("S", "symplectic matrix"),
            (
                "vacuum",
                "the input is the vacuum (drops the first interferometer)",
            ),
            TOL,
        ],
    },
];

/// The reading of an operation (by canonical name or alias), if the table has it.
pub fn doc(name: &str) -> Option<&'static GateDoc> {
    let spec = gates::lookup(name)?;
    DOCS.iter().find(|d| d.name == spec.name)
}

/// The meaning of one parameter of `spec`.
pub fn param_meaning(spec: &GateSpec, param: &str) -> Option<&'static str> {
    let d = DOCS.iter().find(|d| d.name == spec.name)?;
    d.params.iter().find(|(p, _)| *p == param).map(|(_, m)| *m)
}

/// Every documented operation.
pub fn all() -> &'static [GateDoc] {
    DOCS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_and_parameter_is_documented_and_nothing_else() {
        for spec in gates::all() {
            let d = DOCS
                .iter()
                .find(|d| d.name == spec.name)
                .unwrap_or_else(|| panic!("{} has no doc", spec.name));
            let want: Vec<&str> = spec.params.iter().map(|p| p.name).collect();
            let got: Vec<&str> = d.params.iter().map(|(p, _)| *p).collect();
            assert_eq!(want, got, "parameters of {}", spec.name);
            assert!(!d.convention.is_empty());
        }
        for d in DOCS {
            assert!(
                gates::all().iter().any(|s| s.name == d.name),
                "{} is not in the table",
                d.name
            );
        }
        assert_eq!(DOCS.len(), gates::all().len());
    }
}
