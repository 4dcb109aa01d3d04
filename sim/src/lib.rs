//! sealdem-sim: a discrete element method engine for spheres — Hertz–Mindlin contacts,
//! planar, cylindrical and triangle-mesh walls, periodic and sector boundaries, a Verlet
//! neighbour list, a stability guard and the verification cases. Pure computation: no I/O,
//! no async, no rendering.

pub mod boundary;
pub mod contact;
pub mod force_pass;
pub mod geometry;
pub mod integrate;
pub mod material;
pub mod math;
pub mod measure;
pub mod neighbour;
pub mod par;
pub mod particles;
pub mod scene;
pub mod verify;
pub mod world;

pub use math::Vec3;
pub use world::World;
