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
    Body, ContactState, DT_SAFETY, Diagnostics, Internal, Snapshot, World, WorldParams, stable_dt,
};

#[cfg(test)]
mod tests;
