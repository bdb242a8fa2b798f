//! The discrete element engine: particles, the paper's contact law (and Hooke for comparisons),
//! walls, hierarchical linked cells with a Verlet list, and deterministic parallel stepping.

mod contact;
mod lanes;
pub mod law;
pub mod neighbours;
mod slices;
pub mod vec3;
pub mod walls;
pub mod world;

pub use law::{ContactGeom, HookeLaw, LaneLaw, NormalLaw, Tangential, VolumeLaw};
pub use walls::{Cylinder, Face, Plane, Wall};
pub use world::{
    Body, ContactState, DT_SAFETY, Diagnostics, Internal, Snapshot, World, WorldParams, material_dt,
    stable_dt,
};

/// The engine's version. Raise it in the commit that changes any bit of what the engine computes
/// for the same inputs (the commit that moves the tests' pinned ids): the recipes of the stages
/// that run the engine (pack, cure, load) carry it, so that a store answers a recipe only with an
/// object the running engine would make (docs/STORE.md, "Recipe key").
pub const ENGINE_VERSION: u64 = 2;

#[cfg(test)]
mod tests;
