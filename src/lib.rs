//! # grainflow
//!
//! Grains and gas flow: explicit grains (molecular dynamics with time-of-contact or
//! soft-sphere collisions) coupled to a gas described by a Darcy pressure field on a coarse
//! lattice, after S. McNamara, E. G. Flekkøy & K. J. Måløy, *Grains and gas flow: molecular
//! dynamics with hydrodynamic interactions*, Phys. Rev. E **61**, 4054 (2000).
//!
//! The map (see `ARCHITECTURE.md`):
//! - [`space`] is the only module that knows the dimension `D`;
//! - [`grains`], [`domain`], [`neighbors`] hold the particles, the box and the neighbour search;
//! - [`collide`] has the collision backends behind [`collide::CollisionBackend`];
//! - [`scene`] reads, validates and builds scenes;
//! - [`gas`] is the Darcy pressure field of the gas (eqs. 1, 8, 13–17) and its backends;
//! - [`decomp`] cuts the box into blocks of lattice nodes and grains for the parallel stages;

pub mod collide;
pub mod decomp;
pub mod diagnostics;
pub mod domain;
pub mod gas;
pub mod grains;
pub mod neighbors;
pub mod output;
pub mod persist;
pub mod rng;
pub mod scene;
pub mod sim;
pub mod space;
