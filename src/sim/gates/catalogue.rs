//! The registry of primitive operations, one registration line each: the executor (`exec`)
//! and the reference simulator ([`super::gate::Gate`]) both run what is registered here. A
//! primitive's numeric facts are its file's `pub const` [`GateDef`]; its language facts
//! (parameters, defaults, domains, kinds) are the gate table's row of the same name
//! ([`crate::sema::gates`]).

use super::def::GateDef;
use super::{
    bsgate, ckgate, dgate, displaced_squeezed, kgate, mzgate, passive, rgate, s2gate, sgate, vgate,
};

/// Every primitive, one line each (a primitive's file defines its `pub const`).
pub static PRIMITIVES: &[&GateDef] = &[
    &dgate::DGATE,
    &dgate::COHERENT,
    &sgate::SGATE,
    &sgate::SQUEEZED,
    &displaced_squeezed::DISPLACED_SQUEEZED,
    &rgate::RGATE,
    &kgate::KGATE,
    &vgate::VGATE,
    &bsgate::BSGATE,
    &mzgate::MZGATE,
    &s2gate::S2GATE,
    &ckgate::CKGATE,
    &passive::PASSIVE2,
];

/// The registered primitive of this canonical name (the gate table's spelling).
pub fn lookup(name: &str) -> Option<&'static GateDef> {
    PRIMITIVES.iter().copied().find(|d| d.name == name)
}
