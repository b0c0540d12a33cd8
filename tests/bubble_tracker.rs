//! The bubble tracker on synthetic solid-fraction fields: merges, rises, splits, refills.
//!
//! Each field is a uniform bed (φs = 0.5, about the settled bed's 0.54) with voids (φs = 0.05)
//! painted as unions of discs on a 40 l × 40 l grid (l = 1); bubbles are nodes under 0.2, at
//! least 4 of them, as in the fluidized-bed scenes.

use grainflow::diagnostics::bubbles::{self, Bubble, Tracker};
use grainflow::domain::Domain;
use grainflow::gas::Grid;
use grainflow::space::Vector;

const BED: f64 = 0.5;
const VOID: f64 = 0.05;
const THRESHOLD: f64 = 0.2;
const MIN_NODES: usize = 4;
/// g in model units (Fr = 1).
const G: f64 = 1.0;

fn grid() -> Grid<2> {
    Grid::try_new(&Domain::new(Vector::<2>::new(40.0, 40.0), [false, false]), 1.0).unwrap()
}

/// A void painted as discs `(x, z, r)`.
type Discs = Vec<(f64, f64, f64)>;

/// φs per node: `BED`, `VOID` inside any of the discs `(x, z, r)`.
fn field(grid: &Grid<2>, discs: &[(f64, f64, f64)]) -> Vec<f64> {
    (0..grid.len())
        .map(|k| {
            let p = grid.position(k);
            let inside = discs.iter().any(|&(x, z, r)| (p[0] - x).powi(2) + (p[1] - z).powi(2) < r * r);
            if inside { VOID } else { BED }
        })
        .collect()
}

fn find(grid: &Grid<2>, discs: &[(f64, f64, f64)]) -> Vec<Bubble> {
    bubbles::find(grid, &field(grid, discs), THRESHOLD, MIN_NODES)
}

/// Track the outputs `(t, discs)` in order; the bubbles of every output.
fn track(outputs: &[(f64, Discs)]) -> (Tracker, Vec<Vec<Bubble>>) {
    let g = grid();
    let mut tr = Tracker::default();
    let mut all = Vec::new();
    for (t, discs) in outputs {
        let mut b = find(&g, discs);
        tr.update(&g, G, *t, &mut b);
        all.push(b);
    }
    (tr, all)
}

fn ids(b: &[Bubble]) -> Vec<u64> {
    let mut v: Vec<u64> = b.iter().map(|b| b.id).collect();
    v.sort();
    v
}

#[test]
fn two_bubbles_side_by_side_merge_into_one() {
    let (tr, all) = track(&[
        (0.0, vec![(14.0, 12.0, 2.2), (22.0, 12.0, 2.2)]),
        (0.5, vec![(15.5, 12.5, 2.2), (18.0, 12.5, 1.8), (20.5, 12.5, 2.2)]),
    ]);
    assert_eq!(all[0].len(), 2);
    assert_eq!(all[1].len(), 1);
    assert_eq!(tr.coalescences, 1);
    // the merged bubble carries one of its predecessors' identities
    assert!(ids(&all[0]).contains(&all[1][0].id));
    assert!(tr.rise_samples.is_empty(), "a merged bubble gives no rise sample");
}

#[test]
fn trailing_bubble_caught_up_from_below_merges() {
    // the classic 2D coalescence: a trailing bubble accelerates in the wake of the one ahead
    let (tr, all) =
        track(&[(0.0, vec![(20.0, 22.0, 3.0), (20.0, 15.0, 2.4)]), (0.5, vec![(20.0, 22.5, 3.0), (20.0, 17.0, 2.4)])]);
    assert_eq!((all[0].len(), all[1].len()), (2, 1));
    assert_eq!(tr.coalescences, 1);
}

#[test]
fn small_bubble_absorbed_while_a_new_one_forms_beside_it() {
    // B (large) swallows A; a new small bubble C appears just beyond A. A's centroid is nearer
    // C than the merged bubble's centroid, but A's nodes overlap the merged bubble, not C.
    let (tr, all) = track(&[
        (0.0, vec![(20.0, 20.0, 4.0), (26.5, 20.0, 1.6)]),
        (0.5, vec![(20.0, 20.5, 4.0), (25.0, 20.5, 1.6), (30.0, 21.0, 1.6)]),
    ]);
    assert_eq!((all[0].len(), all[1].len()), (2, 2));
    assert_eq!(tr.coalescences, 1);
    assert_eq!(tr.births, 3, "the two at the start, then C");
    let big0 = all[0].iter().max_by(|a, b| a.measure.total_cmp(&b.measure)).unwrap();
    let big1 = all[1].iter().max_by(|a, b| a.measure.total_cmp(&b.measure)).unwrap();
    assert_eq!(big1.id, big0.id, "the merged bubble keeps the larger predecessor's identity");
    let c = all[1].iter().find(|b| b.centroid[0] > 28.0).unwrap();
    assert!(!ids(&all[0]).contains(&c.id), "C must not inherit A's identity");
    assert!(tr.rise_samples.is_empty());
}

#[test]
fn rising_bubble_gives_rise_samples_and_no_coalescence() {
    let outputs: Vec<_> = (0..5).map(|k| (k as f64, vec![(20.0, 10.0 + k as f64, 2.5)])).collect();
    let (tr, all) = track(&outputs);
    assert!(all.iter().all(|b| b.len() == 1));
    assert!(all.iter().all(|b| b[0].id == all[0][0].id), "one identity throughout");
    assert_eq!(tr.coalescences, 0);
    assert_eq!(tr.rise_samples.len(), 4);
    for &(d, u) in &tr.rise_samples {
        assert!((u - 1.0).abs() < 1e-12, "rise speed {u}");
        assert!((d - all[0][0].equivalent_diameter).abs() < 1e-12);
    }
}

#[test]
fn splitting_bubble_is_no_coalescence() {
    let (tr, all) = track(&[
        (0.0, vec![(16.0, 12.0, 2.2), (20.0, 12.0, 2.2), (24.0, 12.0, 2.2)]),
        (0.5, vec![(15.5, 12.5, 2.2), (24.5, 12.5, 2.2)]),
    ]);
    assert_eq!((all[0].len(), all[1].len()), (1, 2));
    assert_eq!(tr.coalescences, 0);
    assert_eq!(tr.splits, 1);
    let old = all[0][0].id;
    assert_eq!(all[1].iter().filter(|b| b.id == old).count(), 1, "one part keeps the identity");
}

#[test]
fn bubble_refilling_next_to_a_neighbour_is_no_coalescence() {
    // A rises, B beside it (one solid node column between them) refills
    let (tr, all) = track(&[(0.0, vec![(14.0, 12.0, 2.2), (19.5, 12.0, 2.2)]), (1.0, vec![(14.0, 13.0, 2.2)])]);
    assert_eq!((all[0].len(), all[1].len()), (2, 1));
    assert_eq!(tr.coalescences, 0);
    assert_eq!(tr.vanished, 1);
    assert_eq!(tr.rise_samples.len(), 1);
    let a0 = all[0].iter().find(|b| b.centroid[0] < 17.0).unwrap();
    assert_eq!(all[1][0].id, a0.id);
}

#[test]
fn neighbours_rising_side_by_side_keep_their_identities() {
    let outputs: Vec<_> = (0..6)
        .map(|k| (0.5 * k as f64, vec![(14.0, 10.0 + 0.5 * k as f64, 2.2), (21.0, 10.0 + 0.5 * k as f64, 2.2)]))
        .collect();
    let (tr, all) = track(&outputs);
    assert!(all.iter().all(|b| b.len() == 2));
    assert!(all.iter().all(|b| ids(b) == ids(&all[0])));
    assert_eq!((tr.coalescences, tr.births, tr.vanished, tr.splits), (0, 2, 0, 0));
    // the node sets are symmetric about the disc centres, so each centroid rises 0.5 l per 0.5 τ
    assert_eq!(tr.rise_samples.len(), 10);
    assert!(tr.rise_samples.iter().all(|s| (s.1 - 1.0).abs() < 1e-12), "{:?}", tr.rise_samples);
}

#[test]
fn split_that_heals_is_a_rejoin_not_a_coalescence() {
    // a void pinches off along a thin neck for one output and joins again
    let whole = vec![(16.0, 12.0, 2.2), (20.0, 12.0, 2.2), (24.0, 12.0, 2.2)];
    let (tr, all) = track(&[
        (0.0, whole.clone()),
        (0.25, vec![(15.5, 12.0, 2.2), (24.5, 12.0, 2.2)]),
        (0.5, whole.iter().map(|&(x, z, r)| (x, z + 0.5, r)).collect()),
    ]);
    assert_eq!(all.iter().map(|b| b.len()).collect::<Vec<_>>(), vec![1, 2, 1]);
    assert_eq!((tr.splits, tr.coalescences, tr.rejoins), (1, 0, 1));
    assert_eq!(all[2][0].id, all[0][0].id);
}

#[test]
fn merger_of_a_split_part_with_a_stranger_is_a_coalescence() {
    // A splits into A and A'; A' then merges with B (born separately): one coalescence
    let (tr, all) = track(&[
        (0.0, vec![(12.0, 12.0, 2.2), (16.0, 12.0, 2.2), (28.0, 12.0, 2.2)]),
        (0.25, vec![(11.5, 12.0, 2.2), (16.5, 12.0, 2.2), (28.0, 12.0, 2.2)]),
        (0.5, vec![(11.5, 12.0, 2.2), (17.0, 12.0, 2.2), (21.0, 12.0, 2.2), (25.0, 12.0, 2.2), (28.0, 12.0, 2.2)]),
    ]);
    assert_eq!(all.iter().map(|b| b.len()).collect::<Vec<_>>(), vec![2, 3, 2]);
    assert_eq!((tr.splits, tr.coalescences, tr.rejoins), (1, 1, 0));
}
