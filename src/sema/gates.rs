//! The one gate table: every Strawberry Fields operation (gates, state preparations, channels,
//! measurements, decompositions) with its parameters, defaults, mode count and backends.
//!
//! Everything else (sema checks, lowering, the simulator's dispatch, the drawer) asks this
//! table; gate facts are not spread over `match` arms elsewhere.

/// What kind of operation a table entry is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OpKind {
    Gate,
    Preparation,
    Channel,
    Measurement,
    Decomposition,
}

/// How many modes an operation acts on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeCount {
    Exactly(usize),
    /// One or more (e.g. `MeasureFock`, `Interferometer`: fixed by the matrix size).
    AtLeast(usize),
}

/// The value type a parameter takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamKind {
    /// A real number (an int is accepted); may be symbolic (inputs, params, `{free}`, `qN`).
    Real,
    /// A complex (or real) number.
    Complex,
    /// A non-negative integer (Fock state index, photon number).
    Int,
    /// A (complex) matrix / array.
    Array,
    Bool,
    Str,
}

/// A parameter's default value, where it has one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DefaultValue {
    Real(f64),
    Int(i64),
    Bool(bool),
    Str(&'static str),
    /// Default is `None` in Strawberry Fields (e.g. optional matrices, `select`).
    None,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: ParamKind,
    /// `None`: required.
    pub default: Option<DefaultValue>,
    /// The values an argument may take beyond its kind (checked for constants by lowering,
    /// E0233, and for values known only at run time by the executor, in the same words).
    pub domain: Domain,
}

/// The values a parameter's argument must take, beyond its kind.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Domain {
    /// Any value of its kind.
    Any,
    /// A real number in `[lo, hi]` (`hi = inf`: `>= lo`).
    Interval(f64, f64),
    /// A photon number: an integer in `0..cutoff`.
    PhotonNumber,
    /// A unitary square matrix, one row per mode the operation acts on.
    Unitary,
}

/// How far `U^dagger U` may be from the identity (max abs entry) for `Domain::Unitary`.
pub const UNITARY_TOLERANCE: f64 = 1e-6;

impl Domain {
    /// Why the real value `x` of parameter `name` is outside the domain (`None`: inside).
    /// `cutoff` bounds photon numbers where it is known.
    pub fn check_real(&self, name: &str, x: f64, cutoff: Option<usize>) -> Option<String> {
        match *self {
            Domain::Any | Domain::Unitary => None,
            Domain::Interval(lo, hi) => {
                let inside = x >= lo && x <= hi;
                (!inside).then(|| {
                    if hi == f64::INFINITY {
                        format!("`{name}` must be >= {lo}, got {x}")
                    } else {
                        format!("`{name}` must be in [{lo}, {hi}], got {x}")
                    }
                })
            }
            Domain::PhotonNumber => {
                let below = cutoff.is_none_or(|c| x < c as f64);
                let ok = x >= 0.0 && x.fract() == 0.0 && below;
                (!ok).then(|| match cutoff {
                    Some(c) => format!(
                        "`{name}` must be a photon number, an integer in 0..{c} (below the \
                         cutoff {c}), got {x}"
                    ),
                    None => format!("`{name}` must be a photon number (an integer >= 0), got {x}"),
                })
            }
        }
    }

    /// Why the matrix (`shape`, row-major `data`) of parameter `name` of an operation on
    /// `modes` modes is outside the domain (`None`: inside).
    pub fn check_matrix(
        &self,
        name: &str,
        shape: &[usize],
        data: &[num_complex::Complex64],
        modes: usize,
    ) -> Option<String> {
        if *self != Domain::Unitary {
            return None;
        }
        let n = match shape {
            [r, c] if r == c => *r,
            _ => {
                let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
                return Some(format!(
                    "`{name}` must be a square matrix, got shape [{}]",
                    dims.join(", ")
                ));
            }
        };
        if n != modes {
            return Some(format!(
                "`{name}` is {n} x {n}, but the operation acts on {modes} mode{}: it needs \
                 one row per mode",
                if modes == 1 { "" } else { "s" }
            ));
        }
        // max |(U^dagger U - 1)_ij|
        let mut worst: f64 = 0.0;
        for i in 0..n {
            for j in 0..n {
                let mut dot = num_complex::Complex64::new(0.0, 0.0);
                for k in 0..n {
                    dot += data[k * n + i].conj() * data[k * n + j];
                }
                let target = if i == j { 1.0 } else { 0.0 };
                worst = worst.max((dot - target).norm());
            }
        }
        (worst.is_nan() || worst > UNITARY_TOLERANCE).then(|| {
            format!(
                "`{name}` must be unitary: U^dagger U differs from the identity by {worst:.3e} \
                 (tolerance {UNITARY_TOLERANCE:e})"
            )
        })
    }
}

/// Backends of Strawberry Fields 0.23 that support an operation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Backends {
    pub fock: bool,
    pub gaussian: bool,
    pub bosonic: bool,
    pub tf: bool,
}

/// A shorthand that stands for another operation with some parameters fixed
/// (`MeasureX` is `MeasureHomodyne(phi=0)`, `MeasureP` is `MeasureHomodyne(phi=pi/2)`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shorthand {
    /// Canonical name of the operation it expands to.
    pub op: &'static str,
    /// Parameters fixed by the shorthand, by name.
    pub fixed: &'static [(&'static str, f64)],
}

/// One row of the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GateSpec {
    /// Canonical name as Strawberry Fields spells it.
    pub name: &'static str,
    /// Other names for the same operation (`Vac` for `Vacuum`, `Fourier` for `Fouriergate`, ...).
    pub aliases: &'static [&'static str],
    pub kind: OpKind,
    pub modes: ModeCount,
    /// Constructor parameters in Strawberry Fields' order, with its defaults.
    pub params: &'static [ParamSpec],
    pub backends: Backends,
    /// True when `cvc`'s own simulator executes it (Fock backend, pure or mixed state).
    pub simulated: bool,
    /// True when `cvc`'s simulator provides the derivative with respect to its real parameters.
    pub differentiable: bool,
    /// Set for a row that is a shorthand of another row (`MeasureX`); such a row has no
    /// parameters of its own.
    pub shorthand_for: Option<Shorthand>,
    /// Positional arguments beyond `params` that Strawberry Fields' own Blackbird serializer
    /// writes. Only `Fouriergate`: SF 0.23 stores its fixed angle pi/2 as a parameter and
    /// serializes it (`Fouriergate(1.5707963267948966)`), which Blackbird accepts but SF's
    /// loader then rejects (`Fouriergate()` takes no arguments). A checker should accept these
    /// with a warning so that every program Blackbird accepts still checks.
    pub serialized_extra: usize,
}

impl GateSpec {
    /// The alias form without parentheses (`MeasureX | 0`, `Vac | 0`) is allowed exactly when
    /// every parameter has a default.
    pub fn allows_no_parens(&self) -> bool {
        self.params.iter().all(|p| p.default.is_some())
    }

    /// Number of parameters that must be given.
    pub fn required_params(&self) -> usize {
        self.params.iter().filter(|p| p.default.is_none()).count()
    }

    /// The parameter of that name, if the operation has one (for keyword arguments).
    pub fn param(&self, name: &str) -> Option<&'static ParamSpec> {
        self.params.iter().find(|p| p.name == name)
    }

    /// The most positional arguments that may be given, counting `serialized_extra`.
    pub fn max_positional(&self) -> usize {
        self.params.len() + self.serialized_extra
    }

    /// True when `n` is a positional-argument count the operation accepts in itself
    /// (without the serializer's extras); keyword arguments may supply the rest.
    pub fn accepts_positional(&self, n: usize) -> bool {
        n <= self.params.len()
    }

    /// Whether the given backend of Strawberry Fields 0.23 runs it.
    pub fn runs_on(&self, backend: &str) -> bool {
        match backend {
            "fock" => self.backends.fock,
            "gaussian" => self.backends.gaussian,
            "bosonic" => self.backends.bosonic,
            "tf" => self.backends.tf,
            _ => false,
        }
    }
}

const fn p(name: &'static str, kind: ParamKind) -> ParamSpec {
    ParamSpec {
        name,
        kind,
        default: None,
        domain: Domain::Any,
    }
}

const fn pd(name: &'static str, kind: ParamKind, default: DefaultValue) -> ParamSpec {
    ParamSpec {
        name,
        kind,
        default: Some(default),
        domain: Domain::Any,
    }
}

/// `spec` restricted to `domain`.
const fn within(mut spec: ParamSpec, domain: Domain) -> ParamSpec {
    spec.domain = domain;
    spec
}

/// Backend set from the four flags, in the order fock, gaussian, bosonic, tf.
const fn be(fock: bool, gaussian: bool, bosonic: bool, tf: bool) -> Backends {
    Backends {
        fock,
        gaussian,
        bosonic,
        tf,
    }
}

const ALL_BACKENDS: Backends = be(true, true, true, true);
/// Non-Gaussian operations that need a Fock representation (`fock` and `tf`).
const FOCK_TF: Backends = be(true, false, false, true);

/// A row with the common defaults: no aliases, not simulated, not differentiable.
const fn row(
    name: &'static str,
    kind: OpKind,
    modes: ModeCount,
    params: &'static [ParamSpec],
    backends: Backends,
) -> GateSpec {
    GateSpec {
        name,
        aliases: &[],
        kind,
        modes,
        params,
        backends,
        simulated: false,
        differentiable: false,
        shorthand_for: None,
        serialized_extra: 0,
    }
}

/// A gate that cvc simulates and differentiates.
const fn gate(
    name: &'static str,
    modes: ModeCount,
    params: &'static [ParamSpec],
    backends: Backends,
) -> GateSpec {
    GateSpec {
        simulated: true,
        differentiable: true,
        ..row(name, OpKind::Gate, modes, params, backends)
    }
}

/// A preparation that cvc simulates (not differentiated: the simulator's derivatives are
/// those of gates; a trainable preparation is written as vacuum followed by gates).
const fn prep(
    name: &'static str,
    modes: ModeCount,
    params: &'static [ParamSpec],
    backends: Backends,
) -> GateSpec {
    GateSpec {
        simulated: true,
        ..row(name, OpKind::Preparation, modes, params, backends)
    }
}

use DefaultValue as D;
use ModeCount::{AtLeast, Exactly};
use ParamKind::*;

/// `select` of the Fock-type measurements: a photon number per mode (an int or a list).
const SELECT_LIST: ParamSpec = pd("select", Array, D::None);

/// The table, from `strawberryfields/ops.py` of Strawberry Fields 0.23 (constructor
/// signatures, `ns`) and its compilers `fock`, `gaussian`, `bosonic` (primitives and
/// decompositions) together with the backend methods that exist: an operation "runs on" a
/// backend when that backend's compiler accepts it and the backend implements what its
/// `_apply` calls. The `tf` backend uses the `fock` compiler; it lacks `prepare_gkp`,
/// `thermal_loss` and `measure_threshold`. The `fock` backend lacks `gaussian_gate` (so
/// `Ggate`, although a `fock` primitive, fails there) and `thermal_loss`.
///
/// Order: gates, preparations, channels, measurements, decompositions.
static TABLE: &[GateSpec] = &[
    // ---- gates (SF `ops.gates` plus `sMZgate`, `Ggate`, which SF leaves out of `__all__`)
    // D(alpha), alpha = r e^{i phi}.
    gate(
        "Dgate",
        Exactly(1),
        &[p("r", Real), pd("phi", Real, D::Real(0.0))],
        ALL_BACKENDS,
    ),
    // X(x) = D(x / sqrt(2 hbar)): position displacement.
    gate("Xgate", Exactly(1), &[p("x", Real)], ALL_BACKENDS),
    // Z(p) = D(i p / sqrt(2 hbar)): momentum displacement.
    gate("Zgate", Exactly(1), &[p("p", Real)], ALL_BACKENDS),
    // S(z), z = r e^{i phi}.
    gate(
        "Sgate",
        Exactly(1),
        &[p("r", Real), pd("phi", Real, D::Real(0.0))],
        ALL_BACKENDS,
    ),
    // P(s) = exp(i s x^2 / (2 hbar)): quadratic phase.
    gate("Pgate", Exactly(1), &[p("s", Real)], ALL_BACKENDS),
    // V(gamma) = exp(i gamma x^3 / (3 hbar)): cubic phase, non-Gaussian.
    gate("Vgate", Exactly(1), &[p("gamma", Real)], FOCK_TF),
    // K(kappa) = exp(i kappa n^2): Kerr, non-Gaussian.
    gate("Kgate", Exactly(1), &[p("kappa", Real)], FOCK_TF),
    // R(theta) = exp(i theta n).
    gate("Rgate", Exactly(1), &[p("theta", Real)], ALL_BACKENDS),
    // BS(theta, phi); SF default is the 50:50 beamsplitter theta = pi/4.
    gate(
        "BSgate",
        Exactly(2),
        &[
            pd("theta", Real, D::Real(std::f64::consts::FRAC_PI_4)),
            pd("phi", Real, D::Real(0.0)),
        ],
        ALL_BACKENDS,
    ),
    // Mach-Zehnder: internal and external phases (gaussian/bosonic by decomposition).
    gate(
        "MZgate",
        Exactly(2),
        &[p("phi_in", Real), p("phi_ex", Real)],
        ALL_BACKENDS,
    ),
    // Symmetric Mach-Zehnder; not in SF's `__all__`, so not in Blackbird's op list, and not
    // in the bosonic compiler's decompositions. cvc does not simulate it.
    row(
        "sMZgate",
        OpKind::Gate,
        Exactly(2),
        &[p("phi_in", Real), p("phi_ex", Real)],
        be(true, true, false, true),
    ),
    // S2(z), z = r e^{i phi}: two-mode squeezing.
    gate(
        "S2gate",
        Exactly(2),
        &[p("r", Real), pd("phi", Real, D::Real(0.0))],
        ALL_BACKENDS,
    ),
    // CX(s) = exp(-i s x1 p2 / hbar); SF default s = 1.
    gate(
        "CXgate",
        Exactly(2),
        &[pd("s", Real, D::Real(1.0))],
        ALL_BACKENDS,
    ),
    // CZ(s) = exp(i s x1 x2 / hbar); SF default s = 1.
    gate(
        "CZgate",
        Exactly(2),
        &[pd("s", Real, D::Real(1.0))],
        ALL_BACKENDS,
    ),
    // CK(kappa) = exp(i kappa n1 n2): cross-Kerr, non-Gaussian.
    gate("CKgate", Exactly(2), &[p("kappa", Real)], FOCK_TF),
    // F = R(pi/2); no parameters (see `serialized_extra`), hence nothing to differentiate.
    GateSpec {
        aliases: &["Fourier"],
        differentiable: false,
        serialized_extra: 1,
        ..gate("Fouriergate", Exactly(1), &[], ALL_BACKENDS)
    },
    // General Gaussian gate from a symplectic S and displacement d; not in SF's `__all__`.
    // Only the tf backend implements `gaussian_gate`.
    row(
        "Ggate",
        OpKind::Gate,
        AtLeast(1),
        &[p("S", Array), p("d", Array)],
        be(false, false, false, true),
    ),
    // ---- state preparations
    GateSpec {
        aliases: &["Vac"],
        ..prep("Vacuum", Exactly(1), &[], ALL_BACKENDS)
    },
    prep(
        "Coherent",
        Exactly(1),
        &[pd("r", Real, D::Real(0.0)), pd("phi", Real, D::Real(0.0))],
        ALL_BACKENDS,
    ),
    // SF names the squeezing phase `p` here (not `phi`).
    prep(
        "Squeezed",
        Exactly(1),
        &[pd("r", Real, D::Real(0.0)), pd("p", Real, D::Real(0.0))],
        ALL_BACKENDS,
    ),
    prep(
        "DisplacedSqueezed",
        Exactly(1),
        &[
            pd("r_d", Real, D::Real(0.0)),
            pd("phi_d", Real, D::Real(0.0)),
            pd("r_s", Real, D::Real(0.0)),
            pd("phi_s", Real, D::Real(0.0)),
        ],
        ALL_BACKENDS,
    ),
    // Thermal state of mean photon number n (a mixed state).
    prep(
        "Thermal",
        Exactly(1),
        // A mean photon number: nbar >= 0.
        &[within(
            pd("n", Real, D::Real(0.0)),
            Domain::Interval(0.0, f64::INFINITY),
        )],
        ALL_BACKENDS,
    ),
    prep(
        "Fock",
        Exactly(1),
        &[within(pd("n", Int, D::Int(0)), Domain::PhotonNumber)],
        be(true, false, true, true),
    ),
    // Cat state with alpha = a e^{i phi} and parity angle theta = p pi; `representation`,
    // `ampl_cutoff` and `D` only matter to the bosonic backend.
    prep(
        "Catstate",
        Exactly(1),
        &[
            pd("a", Real, D::Real(0.0)),
            pd("phi", Real, D::Real(0.0)),
            pd("p", Real, D::Int(0)),
            pd("representation", Str, D::Str("complex")),
            pd("ampl_cutoff", Real, D::Real(1e-12)),
            pd("D", Real, D::Int(2)),
        ],
        be(true, false, true, true),
    ),
    // Finite-energy GKP state; `state` = [theta, phi] of the GKP qubit ([0, 0] when None).
    row(
        "GKP",
        OpKind::Preparation,
        Exactly(1),
        &[
            pd("state", Array, D::None),
            pd("epsilon", Real, D::Real(0.2)),
            pd("ampl_cutoff", Real, D::Real(1e-12)),
            pd("representation", Str, D::Str("real")),
            pd("shape", Str, D::Str("square")),
        ],
        be(true, false, true, false),
    ),
    // A ket (or an SF state object) over as many modes as its shape says.
    prep("Ket", AtLeast(1), &[p("state", Array)], FOCK_TF),
    prep("DensityMatrix", AtLeast(1), &[p("state", Array)], FOCK_TF),
    // Linear combination of Gaussians in phase space: bosonic backend only.
    row(
        "Bosonic",
        OpKind::Preparation,
        AtLeast(1),
        &[
            pd("weights", Array, D::None),
            pd("means", Array, D::None),
            pd("covs", Array, D::None),
        ],
        be(false, false, true, false),
    ),
    // Gaussian state of covariance V (and means r). SF's class is both a Preparation and a
    // Decomposition (the Fock backends decompose it into thermal states and a
    // GaussianTransform); it is listed as a preparation because that is what it does to
    // the state. `decomp` and `tol` are constructor options not serialized by Blackbird.
    prep(
        "Gaussian",
        AtLeast(1),
        &[
            p("V", Array),
            pd("r", Array, D::None),
            pd("decomp", Bool, D::Bool(true)),
            pd("tol", Real, D::Real(1e-6)),
        ],
        ALL_BACKENDS,
    ),
    // ---- channels
    // Pure loss of transmissivity T (cvc: on the mixed state).
    GateSpec {
        simulated: true,
        ..row(
            "LossChannel",
            OpKind::Channel,
            Exactly(1),
            // A transmissivity: the fraction of energy kept, in [0, 1].
            &[within(p("T", Real), Domain::Interval(0.0, 1.0))],
            ALL_BACKENDS,
        )
    },
    // Loss into a thermal bath of mean photon number nbar; SF 0.23 runs it only on gaussian
    // and bosonic (fock/tf `thermal_loss` raise NotImplementedError); cvc simulates it.
    GateSpec {
        simulated: true,
        ..row(
            "ThermalLossChannel",
            OpKind::Channel,
            Exactly(1),
            // A transmissivity in [0, 1] and a bath's mean photon number, >= 0.
            &[
                within(p("T", Real), Domain::Interval(0.0, 1.0)),
                within(p("nbar", Real), Domain::Interval(0.0, f64::INFINITY)),
            ],
            be(false, true, true, false),
        )
    },
    // Measurement-based squeezing (ancilla-assisted): bosonic only.
    row(
        "MSgate",
        OpKind::Channel,
        Exactly(1),
        &[
            p("r", Real),
            pd("phi", Real, D::Real(0.0)),
            pd("r_anc", Real, D::Real(10.0)),
            pd("eta_anc", Real, D::Real(1.0)),
            pd("avg", Bool, D::Bool(true)),
        ],
        be(false, false, true, false),
    ),
    // Passive linear-optical channel given by a real or complex matrix T: gaussian only.
    row(
        "PassiveChannel",
        OpKind::Channel,
        AtLeast(1),
        &[p("T", Array)],
        be(false, true, false, false),
    ),
    // ---- measurements (cvc reads observables instead of sampling: not simulated)
    // `dark_counts`: expected dark counts per mode (a number or a list).
    row(
        "MeasureFock",
        OpKind::Measurement,
        AtLeast(1),
        &[SELECT_LIST, pd("dark_counts", Array, D::None)],
        be(true, true, false, true),
    ),
    row(
        "MeasureThreshold",
        OpKind::Measurement,
        AtLeast(1),
        &[SELECT_LIST],
        be(false, true, true, false),
    ),
    // x_phi = cos(phi) x + sin(phi) p; `select` a real post-selection value.
    row(
        "MeasureHomodyne",
        OpKind::Measurement,
        Exactly(1),
        &[p("phi", Real), pd("select", Real, D::None)],
        ALL_BACKENDS,
    ),
    GateSpec {
        shorthand_for: Some(Shorthand {
            op: "MeasureHomodyne",
            fixed: &[("phi", 0.0)],
        }),
        ..row(
            "MeasureX",
            OpKind::Measurement,
            Exactly(1),
            &[],
            ALL_BACKENDS,
        )
    },
    GateSpec {
        shorthand_for: Some(Shorthand {
            op: "MeasureHomodyne",
            fixed: &[("phi", std::f64::consts::FRAC_PI_2)],
        }),
        ..row(
            "MeasureP",
            OpKind::Measurement,
            Exactly(1),
            &[],
            ALL_BACKENDS,
        )
    },
    // Heterodyne (Husimi Q sampling); `select` a complex value. `MeasureHD` is
    // `MeasureHeterodyne()`, a plain alias.
    GateSpec {
        aliases: &["MeasureHD"],
        ..row(
            "MeasureHeterodyne",
            OpKind::Measurement,
            Exactly(1),
            &[pd("select", Complex, D::None)],
            be(false, true, true, false),
        )
    },
    // ---- decompositions (matrix arguments; Blackbird serializes only the matrix)
    // Unitary U on U.shape[0] modes, decomposed into a beamsplitter mesh.
    GateSpec {
        simulated: true,
        ..row(
            "Interferometer",
            OpKind::Decomposition,
            AtLeast(1),
            &[
                within(p("U", Array), Domain::Unitary),
                pd("mesh", Str, D::Str("rectangular")),
                pd("drop_identity", Bool, D::Bool(true)),
                pd("tol", Real, D::Real(1e-6)),
            ],
            be(true, true, false, true),
        )
    },
    // Embeds a symmetric adjacency matrix A into a GBS device (squeezers + interferometer).
    row(
        "GraphEmbed",
        OpKind::Decomposition,
        AtLeast(1),
        &[
            p("A", Array),
            pd("mean_photon_per_mode", Real, D::Real(1.0)),
            pd("make_traceless", Bool, D::Bool(false)),
            pd("tol", Real, D::Real(1e-6)),
        ],
        be(true, true, false, true),
    ),
    // Bipartite graph. `edges=False` (default): A is the full 2n x 2n adjacency matrix, on
    // A.shape[0] modes; `edges=True`: A is the n x n biadjacency block, on 2n modes. SF stores
    // (and Blackbird serializes) only the biadjacency block B.
    row(
        "BipartiteGraphEmbed",
        OpKind::Decomposition,
        AtLeast(2),
        &[
            p("A", Array),
            pd("mean_photon_per_mode", Real, D::Real(1.0)),
            pd("edges", Bool, D::Bool(false)),
            pd("drop_identity", Bool, D::Bool(true)),
            pd("tol", Real, D::Real(1e-6)),
        ],
        be(true, true, false, true),
    ),
    // Symplectic S on S.shape[0] / 2 modes (Bloch-Messiah into interferometers and squeezers).
    GateSpec {
        simulated: true,
        ..row(
            "GaussianTransform",
            OpKind::Decomposition,
            AtLeast(1),
            &[
                p("S", Array),
                pd("vacuum", Bool, D::Bool(false)),
                pd("tol", Real, D::Real(1e-10)),
            ],
            be(true, true, false, true),
        )
    },
];

/// All operations.
pub fn all() -> &'static [GateSpec] {
    TABLE
}

/// Looks an operation up by its name or an alias (case-sensitive, as Blackbird).
pub fn lookup(name: &str) -> Option<&'static GateSpec> {
    TABLE
        .iter()
        .find(|g| g.name == name || g.aliases.contains(&name))
}

/// The operation a row stands for, with the parameters it fixes: a shorthand row
/// (`MeasureX`) resolves to its target (`MeasureHomodyne`, `phi = 0`); any other row to itself.
pub fn canonical(spec: &'static GateSpec) -> (&'static GateSpec, &'static [(&'static str, f64)]) {
    match spec.shorthand_for {
        Some(sh) => match lookup(sh.op) {
            Some(target) => (target, sh.fixed),
            None => (spec, &[]),
        },
        None => (spec, &[]),
    }
}

/// Every accepted spelling: each canonical name followed by its aliases, in table order.
pub fn all_names() -> impl Iterator<Item = &'static str> {
    TABLE
        .iter()
        .flat_map(|g| std::iter::once(g.name).chain(g.aliases.iter().copied()))
}

/// The nearest known name to a misspelt one (for "did you mean `Sgate`?"), if any is close:
/// [`suggest::nearest`](super::suggest::nearest) over every spelling in table order (so ties
/// go to the earlier row, gates first). A name differing only in case (`sgate`) finds its
/// table spelling.
pub fn suggest(name: &str) -> Option<&'static str> {
    super::suggest::nearest(name, all_names())
}
