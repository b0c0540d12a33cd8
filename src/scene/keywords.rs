//! The scene keys whose value is one word of a fixed set, as typed enums (serde reads and
//! writes the word; a word outside the set is refused when the scene is parsed, the message
//! naming the key and the words allowed), and the two keys that take a number or a word
//! (`collisions.dt`: [`DtSpec`]; a box length: [`Extent`]). Re-exported by [`super::spec`].

use serde::{Deserialize, Serialize};

/// A scene key whose value is one word of a fixed set: a typed enum that reads and writes the
/// word (serde), names it (`as_str`, `Display`) and lists every value (`ALL`). A word outside
/// the set is refused when the scene is parsed, the message naming the key and the words
/// allowed.
macro_rules! keyword {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $v:ident = $s:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum $name {
            $($(#[$vm])* #[serde(rename = $s)] $v),+
        }

        impl $name {
            /// Every value, in the order the docs list them.
            pub const ALL: &'static [$name] = &[$($name::$v),+];

            /// The word the scene file uses.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($name::$v => $s),+
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

keyword! {
    /// `collisions.backend`: how grains collide (`docs/model.md` §8, §11). Both are always
    /// names the scene may use; a backend whose cargo feature is off is refused by
    /// [`validate`](super::validate()) naming the feature.
    ///
    /// ```
    /// use grainflow::scene::{self, Backend};
    ///
    /// let text = "dim = 2\n[domain]\nsize = [4.0, 4.0]\n[collisions]\nbackend = \"soft_sphere\"\n\
    ///     [run]\nduration = 0.01\noutput_every = 0.01\n";
    /// let spec = scene::parse(text, &[])?;
    /// assert_eq!(spec.collisions.backend, Backend::SoftSphere);
    /// assert_eq!(Backend::ALL.iter().map(|b| b.as_str()).collect::<Vec<_>>(), ["time_of_contact", "soft_sphere"]);
    /// // a word outside the set is refused when the scene is parsed, naming the key and the words
    /// let err = scene::parse(text, &["collisions.backend=hard_sphere".into()]).unwrap_err().to_string();
    /// assert!(err.contains("collisions.backend") && err.contains("time_of_contact"), "{err}");
    /// # Ok::<(), grainflow::scene::SceneError>(())
    /// ```
    Backend {
        /// Time-of-contact hard spheres, the paper's scheme (§8; feature `time-of-contact`).
        TimeOfContact = "time_of_contact",
        /// Spring–dashpot or Hertz soft spheres (§11; feature `soft-sphere`).
        SoftSphere = "soft_sphere",
    }
}

keyword! {
    /// `collisions.law`: the soft-sphere contact law (`docs/model.md` §11).
    Law {
        /// Linear spring–dashpot, `F_n = k δ + γ u` (M21; the default).
        Linear = "linear",
        /// Hertz with Tsuji damping, `F_n = k δ^{3/2} + α(r) √(m* k) δ^{1/4} u` (M22).
        Hertz = "hertz",
    }
}

keyword! {
    /// `collisions.resting`: how time-of-contact carries resting contacts (`docs/model.md` §9).
    Resting {
        /// The elastic rule alone, the paper's scheme.
        Collisions = "collisions",
        /// Accumulated, warm-started contact impulses (projected Gauss–Seidel, §9).
        ContactDynamics = "contact_dynamics",
    }
}

keyword! {
    /// `grains.settle`: how an `init = "settled"` bed ends its settling.
    Settle {
        /// After `grains.settle_time` (default 2 τ).
        Time = "time",
        /// At rest ([`SETTLE_KINETIC`](super::SETTLE_KINETIC),
        /// [`SETTLE_HEIGHT`](super::SETTLE_HEIGHT)), `settle_time` the cap.
        Converged = "converged",
    }
}

keyword! {
    /// `gas.solver`: the pressure backend integrating eq. 8 (`docs/model.md` §6).
    Solver {
        /// Forward Euler in flux form, sub-stepped at `h ≤ h_max = min_k c_k / Σ_f T_f`.
        Explicit = "explicit",
        /// The θ-scheme (M14) solved by preconditioned conjugate gradients (feature
        /// `implicit-cg`; the default).
        Implicit = "implicit",
        /// The θ-scheme (M14) solved by sparse Cholesky (faer; feature `direct`): the reference.
        Direct = "direct",
    }
}

keyword! {
    /// `gas.preconditioner`: the PCG preconditioner of `solver = "implicit"` (`docs/model.md` §6).
    PreconditionerKind {
        /// Modified incomplete Cholesky in natural order (sequential triangular solves).
        Mic0 = "mic0",
        /// MIC(0) per block of the lattice's decomposition (parallel), with a coarse level.
        BlockMic0 = "block_mic0",
        /// Incomplete Cholesky without the modification.
        Ic0 = "ic0",
        /// The diagonal.
        Jacobi = "jacobi",
    }
}

keyword! {
    /// `gas.top`: the top boundary of the pressure lattice (`docs/model.md` §5).
    Top {
        /// P = 0 on the top row: gas leaves freely.
        Open = "open",
        /// No flux through the top, as through the other walls.
        Closed = "closed",
    }
}

keyword! {
    /// `gas.wall_deposit`: the halo at walls (`docs/model.md` §3).
    WallDeposit {
        /// Eq. 13, then each wall node pooled with its inner neighbour (the default).
        Pooled = "pooled",
        /// Each grain's accessible interval `[r, L − r]` mapped onto the box.
        Accessible = "accessible",
        /// Eq. 13 as written.
        Plain = "plain",
    }
}

keyword! {
    /// `gas.flux`: the gas flux of the Darcy term (`docs/model.md` §4).
    Flux {
        /// The model as written: a suspension settles at `(1 − φs)³/φs`.
        Model = "model",
        /// The paper's eq. 18 reading, the porosity dropped.
        Eq18 = "eq18",
    }
}

keyword! {
    /// `gas.face_mean`: the permeability of a face between two nodes (`docs/model.md` §5).
    FaceMean {
        /// `2 κ_a κ_b / (κ_a + κ_b)`.
        Harmonic = "harmonic",
        /// `(κ_a + κ_b) / 2`.
        Arithmetic = "arithmetic",
    }
}

keyword! {
    /// `region` of a `[[gas.injection]]` or `[[gas.removal]]` entry.
    Region {
        /// The bottom row of nodes.
        Bottom = "bottom",
        /// The top row of nodes.
        Top = "top",
        /// The nodes `lo ≤ k < hi` per axis (`lo`, `hi` node indices).
        Box = "box",
    }
}

keyword! {
    /// `output.vtk_format`: the encoding of the VTK data arrays.
    VtkFormat {
        /// Full-precision text.
        Ascii = "ascii",
        /// Inline binary, base64.
        Base64 = "base64",
        /// Raw binary appended to the file.
        Appended = "appended",
    }
}

keyword! {
    /// `output.frame_overlay`: what frames draw behind the grains.
    FrameOverlay {
        /// Nothing: a white background.
        None = "none",
        /// The solid fraction φs of the nodes (gas scenes).
        SolidFraction = "solid_fraction",
        /// The pressure P of the nodes (gas scenes).
        Pressure = "pressure",
    }
}

/// `collisions.dt`: a fixed step (τ) or `"adaptive"` (`docs/model.md` §15).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DtSpec {
    /// A fixed step; the resolved scene rounds it to divide `run.output_every`.
    Fixed(f64),
    /// The step follows the state ([`crate::timestep`]).
    Adaptive,
}

impl DtSpec {
    /// The fixed step, if one.
    pub fn fixed(self) -> Option<f64> {
        match self {
            DtSpec::Fixed(v) => Some(v),
            DtSpec::Adaptive => None,
        }
    }
}

impl From<f64> for DtSpec {
    fn from(v: f64) -> Self {
        DtSpec::Fixed(v)
    }
}

impl Serialize for DtSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            DtSpec::Fixed(v) => s.serialize_f64(*v),
            DtSpec::Adaptive => s.serialize_str("adaptive"),
        }
    }
}

impl<'de> Deserialize<'de> for DtSpec {
    fn deserialize<De: serde::Deserializer<'de>>(d: De) -> Result<Self, De::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = DtSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a time step: a positive number (τ) or \"adaptive\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<DtSpec, E> {
                Ok(DtSpec::Fixed(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<DtSpec, E> {
                Ok(DtSpec::Fixed(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<DtSpec, E> {
                Ok(DtSpec::Fixed(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<DtSpec, E> {
                match v {
                    "adaptive" => Ok(DtSpec::Adaptive),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// A length along the vertical axis that may be derived: a number or `"auto"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Extent {
    /// A length in lattice units l.
    Length(f64),
    /// The word `"auto"`: set by `grains.fraction` (checked by `validate`).
    Auto(String),
}
