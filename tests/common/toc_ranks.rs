//! The time-of-contact step across ranks (`grainflow::comm::toc`), shared by `tests/ranks.rs`
//! (ranks as threads) and `tests/mpi_ranks.rs` (ranks as MPI processes).
#![allow(dead_code)]

use super::dem_ranks::DemRun;
use grainflow::collide::Collider;
use grainflow::comm::grains::{DemTraffic, RankError, RankKey};
use grainflow::comm::toc::{RankToc, TocRankConfig, unit_planes};
use grainflow::comm::{Comm, RankSlabs};
use grainflow::domain::Domain;
use grainflow::grains::Grains;

/// A dry time-of-contact scene's initial state, as every rank builds it.
pub struct TocCase<const D: usize> {
    pub all: Grains<D>,
    pub domain: Domain<D>,
    pub cfg: TocRankConfig,
    pub gravity: f64,
    pub dt: f64,
    /// With sleeping: the sleep state the settler left (flags, slow steps, steps since the
    /// support pass).
    pub sleep0: Option<(Vec<u8>, Vec<u32>, u32)>,
}

/// Build `text` (a dry time-of-contact scene): its grains after the packer (and the settler).
pub fn toc_case<const D: usize>(text: &str) -> TocCase<D> {
    let built = super::build::<D>(text);
    let sim = built.sim;
    let cfg = match &sim.collider {
        Collider::TimeOfContact(t) => TocRankConfig {
            restitution: t.restitution,
            skin: t.verlet().skin,
            overlap_limit: t.overlap_limit,
            resting: t.resting().map(|r| r.cfg),
            sleep: t.sleep_config(),
        },
        #[allow(unreachable_patterns)]
        _ => panic!("the scene is a time-of-contact one"),
    };
    let sleep0 = match &sim.collider {
        Collider::TimeOfContact(t) => t.sleep_state().map(|(a, s, k)| (a.to_vec(), s.to_vec(), k)),
        #[allow(unreachable_patterns)]
        _ => None,
    };
    TocCase { all: sim.grains, domain: sim.domain, cfg, gravity: sim.gravity, dt: sim.dt, sleep0 }
}

/// Run `steps` steps of `case` as rank `comm.rank()` over sweep slabs of one length (the rank
/// slabs balanced by grain counts on them); `Some` at rank 0: every step's statistics as bits
/// (collisions, largest overlap, floor impulse, sweeps) and the final state gathered by id;
/// with this rank's traffic.
pub fn toc_on_rank<const D: usize>(
    comm: &impl Comm,
    case: &TocCase<D>,
    steps: u64,
) -> Result<(Option<DemRun<D>>, DemTraffic), RankError> {
    let height = case.domain.size[D - 1];
    let counts = RankSlabs::layer_counts(case.all.pos.iter().map(|x| x[D - 1]), height, 1.0);
    let slabs = RankSlabs::try_balanced(&counts, 1.0, comm.size()).expect("the box splits");
    let planes = unit_planes(height, 1.0);
    let mut toc = RankToc::try_new(comm, &case.all, slabs, &planes, case.cfg, &case.domain, RankKey::Centre, 0.0)
        .expect("a rank's share");
    if let Some((asleep, slow, since)) = &case.sleep0 {
        toc.start_asleep(&case.all, asleep, slow, *since);
    }
    let mut stats = Vec::new();
    for step in 0..steps {
        let s = toc.step(comm, &case.domain, case.gravity, case.dt, step)?;
        stats.push([s.collisions, s.max_overlap.to_bits(), s.floor_impulse.to_bits(), s.iterations]);
    }
    let traffic = toc.traffic();
    Ok((toc.gather(comm)?.map(|last| DemRun { stats, last, traffic }), traffic))
}

/// The settler's bed of 600 spheres on the time-of-contact backend (the soft-sphere bed's
/// grains), at rest on the floor across the slab faces.
pub fn toc_bed_3d() -> String {
    super::dem_ranks::bed_3d("linear")
        .replace("backend = \"soft_sphere\"", "backend = \"time_of_contact\"")
        .replace("law = \"linear\"\n", "")
}

/// The pour of 400 discs from the packer through the slab faces, on the time-of-contact
/// backend.
pub fn toc_pour_2d() -> String {
    super::ranks::POUR_2D.replace("backend = \"soft_sphere\"", "backend = \"time_of_contact\"")
}

/// `text` (a time-of-contact scene) with resting contacts by contact dynamics.
pub fn with_resting(text: &str) -> String {
    let b = "backend = \"time_of_contact\"";
    text.replace(b, &format!("{b}\nresting = \"contact_dynamics\""))
}

/// `text` (a time-of-contact scene) with resting contacts by contact dynamics and sleeping.
pub fn with_sleep(text: &str) -> String {
    with_resting(text).replace("resting = \"contact_dynamics\"", "resting = \"contact_dynamics\"\nsleep = true")
}
