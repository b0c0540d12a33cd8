#![warn(missing_docs)]
//! # grainflow
//!
//! Grains and gas flow: explicit grains (molecular dynamics with time-of-contact or
//! soft-sphere collisions) coupled to a gas described by a Darcy pressure field on a coarse
//! lattice, after S. McNamara, E. G. Flekkøy & K. J. Måløy, *Grains and gas flow: molecular
//! dynamics with hydrodynamic interactions*, Phys. Rev. E **61**, 4054 (2000).
//!
//! The equations as implemented, numbered, with every deviation from the paper and its reason,
//! are in `docs/model.md` in the repository; the code's docs cite it by section.
//!
//! # Quick start
//!
//! The shortest route is a scene: the TOML the `grainflow` program reads, parsed with
//! [`scene::parse`] (or read with [`scene::load`]) and built with [`scene::build`] in the
//! dimension it names. A dry 2D scene, grains on a lattice falling under gravity:
//!
//! ```
//! use grainflow::scene;
//!
//! let text = r#"
//!     dim = 2
//!     [domain]
//!     size = [6.0, 6.0]            # lattice units l; the last axis is vertical
//!     [grains]
//!     init = "lattice"
//!     count = 12
//!     diameter = [0.4, 0.5]
//!     spacing = 0.6
//!     fill_height = 3.0
//!     [run]
//!     duration = 0.05
//!     output_every = 0.05
//! "#;
//! let spec = scene::parse(text, &[])?;
//! let mut built = scene::build::<2>(&spec, std::path::Path::new("."))?;
//! let z0 = built.sim.grains.pos[0][1];
//! built.sim.advance_steps(50)?;
//! assert!(built.sim.grains.pos[0][1] < z0, "grains fall");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The same in 3D, with the dimension read from the scene at run time
//! ([`scene::build_any`]; [`scene::build`] refuses a scene of another dimension with a
//! [`scene::SceneError`], it never panics):
//!
//! ```
//! use grainflow::scene::{self, AnyBuilt};
//!
//! let text = "dim = 3\n[domain]\nsize = [3.0, 3.0, 4.0]\n\
//!     [grains]\ninit = \"lattice\"\ncount = 8\ndiameter = [0.4, 0.5]\nspacing = 0.6\nfill_height = 2.0\n\
//!     [run]\nduration = 0.05\noutput_every = 0.05\n";
//! let spec = scene::parse(text, &[])?;
//! match scene::build_any(&spec, std::path::Path::new("."))? {
//!     AnyBuilt::Two(_) => unreachable!("a 3D scene"),
//!     AnyBuilt::Three(mut b) => {
//!         b.sim.advance_steps(20)?;
//!         assert!(b.sim.grains.kinetic_energy() > 0.0);
//!     }
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! With gas: a `[gas]` table adds the pressure lattice (eq. 8 of the paper, `docs/model.md`
//! §5). Gas blown in at the bottom of a closed box lifts the grains; the gas ledger closes to
//! round-off (`docs/model.md` (M15)):
//!
//! ```
//! use grainflow::scene;
//!
//! let text = r#"
//!     dim = 2
//!     [domain]
//!     size = [6.0, 6.0]
//!     [grains]
//!     init = "lattice"
//!     count = 12
//!     diameter = [0.4, 0.5]
//!     spacing = 0.6
//!     fill_height = 3.0
//!     [gas]
//!     peclet = 2e-4                # the paper's
//!     top = "closed"
//!     [[gas.injection]]
//!     region = "bottom"
//!     volume = 1.0
//!     start = 0.0
//!     end = 1.0
//!     [[gas.removal]]
//!     region = "top"
//!     volume = 1.0
//!     start = 0.0
//!     end = 1.0
//!     [run]
//!     duration = 0.05
//!     output_every = 0.05
//! "#;
//! let mut built = scene::build::<2>(&scene::parse(text, &[])?, std::path::Path::new("."))?;
//! built.sim.advance_steps(20)?;
//! let gas = built.sim.gas.as_ref().expect("a gas scene");
//! assert!(gas.balance().injected > 0.0);
//! assert!(gas.balance().relative_residual() < 1e-10);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! And 3D with gas, the pressure solved by the direct backend (`solver = "direct"`, feature
//! `direct`; the default is `"implicit"`, backward Euler and MIC(0)-PCG, `docs/model.md` §6):
//!
//! ```
//! # #[cfg(feature = "direct")] {
//! use grainflow::scene;
//!
//! let text = "dim = 3\n[domain]\nsize = [3.0, 3.0, 4.0]\n\
//!     [grains]\ninit = \"lattice\"\ncount = 8\ndiameter = [0.4, 0.5]\nspacing = 0.6\nfill_height = 2.0\n\
//!     [gas]\npeclet = 2e-4\nsolver = \"direct\"\n\
//!     [run]\nduration = 0.05\noutput_every = 0.05\n";
//! let mut built = scene::build::<3>(&scene::parse(text, &[])?, std::path::Path::new("."))?;
//! built.sim.advance_steps(10)?;
//! assert!(built.sim.gas.as_ref().unwrap().pressure().iter().all(|p| p.is_finite()));
//! # }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! To write the outputs the program writes (`series.csv`, `summary.json`, frames, VTK,
//! checkpoints), hand the built scene to [`output::run()`]. Scenes can also be made by hand:
//! [`grains::Grains`], [`domain::Domain`], a [`collide::Collider`] and [`sim::Simulation::new`]
//! (see [`sim::Simulation`]).
//!
//! # Features
//!
//! `cli` (the program: clap, indicatif, ctrlc), `time-of-contact`, `soft-sphere`,
//! `implicit-cg`, `direct` (faer), `parallel` (rayon); all on by default. A crate that uses
//! grainflow as a library needs none of the program's dependencies:
//! `grainflow = { default-features = false, features = ["time-of-contact", "implicit-cg"] }`.
//!
//! # Grain storage
//!
//! Grain storage is reordered by cell from time to time (for memory locality), so a slot
//! index is not a grain's identity: [`grains::Grains::id`] is.
//!
//! # Map
//!
//! The map (see `ARCHITECTURE.md`):
//! - [`space`] is the only module that knows the dimension `D`;
//! - [`grains`], [`domain`], [`neighbors`] hold the particles, the box and the neighbour search;
//! - [`collide`] has the collision backends behind [`collide::CollisionBackend`];
//! - [`scene`] reads, validates and builds scenes;
//! - [`gas`] is the Darcy pressure field of the gas (eqs. 1, 8, 13–17) and its backends;
//! - [`decomp`] cuts the box into blocks of lattice nodes and grains for the parallel stages;
//! - [`timestep`] is the adaptive time step (`collisions.dt = "adaptive"`, `docs/model.md` §15);

// Every public item is documented (`missing_docs`).
pub mod checkpoint;
pub mod collide;
pub mod comm;
pub mod decomp;
pub mod diagnostics;
pub mod domain;
pub mod gas;
pub mod grains;
pub mod neighbors;
pub mod output;
pub(crate) mod persist;
pub mod rng;
pub mod scene;
pub mod sim;
pub mod space;
pub mod table;
pub mod timestep;
