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
}

/// Backends of Strawberry Fields 0.23 that support an operation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Backends {
    pub fock: bool,
    pub gaussian: bool,
    pub bosonic: bool,
    pub tf: bool,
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
    pub params: &'static [ParamSpec],
    pub backends: Backends,
    /// True when `cvc`'s own simulator executes it (Fock backend, pure or mixed state).
    pub simulated: bool,
    /// True when the operation has a derivative with respect to its real parameters.
    pub differentiable: bool,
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
}

const fn p(name: &'static str, kind: ParamKind) -> ParamSpec {
    ParamSpec {
        name,
        kind,
        default: None,
    }
}

const fn pd(name: &'static str, kind: ParamKind, default: DefaultValue) -> ParamSpec {
    ParamSpec {
        name,
        kind,
        default: Some(default),
    }
}

const ALL_BACKENDS: Backends = Backends {
    fock: true,
    gaussian: true,
    bosonic: true,
    tf: true,
};

use DefaultValue as D;
use ModeCount::Exactly;
use ParamKind::*;

/// The table. Order: gates, preparations, channels, measurements, decompositions.
static TABLE: &[GateSpec] = &[
    GateSpec {
        name: "Dgate",
        aliases: &[],
        kind: OpKind::Gate,
        modes: Exactly(1),
        params: &[p("r", Real), pd("phi", Real, D::Real(0.0))],
        backends: ALL_BACKENDS,
        simulated: true,
        differentiable: true,
    },
    // The gates helper fills in every other Strawberry Fields operation.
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

/// The nearest known name to a misspelt one (for "did you mean `Sgate`?"), if any is close.
pub fn suggest(name: &str) -> Option<&'static str> {
    let _ = name;
    None // filled in by the gates helper: edit distance over names and aliases
}
