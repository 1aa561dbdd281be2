//! Contacts and rattlers against LAMMPS, particle for particle, on packings LAMMPS jammed.
//!
//! - rattler flags = `compute rattlers/atom radius <d+1> 1000` of current LAMMPS (PyPI build);
//! - after `K` tries LAMMPS has flagged exactly the particles our peel assigns to sweeps ≤ K
//!   (so `ntries` counts Jacobi sweeps and [`Rattlers::sweeps`] says how many are needed);
//! - contact counts = `compute contact/atom` of both builds (the Debian 29 Sep 2021 one runs on
//!   the packing the current build jammed).
//!
//! These tests need both LAMMPS builds (`scripts/test` installs them) and fail loudly without.

use std::collections::HashMap;
use std::path::Path;

use powerjam::contacts::{ContactNetwork, PackingStats, Rattlers};
use powerjam::lammps::data::{read_data_dim, write_data};
use powerjam::lammps::deck::{DeckSpec, NeighborStyle};
use powerjam::lammps::dump::read_packing;
use powerjam::lammps::runner::{Lammps, Target};
use powerjam::packing::{place_dilute, Packing};
use powerjam::protocol::{HaltKe, JamParams};
use powerjam::psd::PowerLaw;
use rand::SeedableRng;

fn lammps(target: Target) -> Lammps {
    Lammps::find(target).unwrap_or_else(|e| panic!("LAMMPS is required for this test: {e}"))
}

fn dilute<const D: usize>(beta: f64, lambda: f64, n: usize, phi0: f64, seed: u64) -> Packing<D> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let law = PowerLaw::new(beta, lambda).unwrap();
    let d = law.sample_guaranteed(n, 5, &mut rng).unwrap();
    place_dilute::<D, _>(&d, phi0, &mut rng).unwrap().0
}

/// Jams `p` with our deck for `target` (all-particle KE halt at 1e-10: at 1e-8 the 2d
/// packing still has a hypostatic (d+1)-core, Z_NR ≈ 3.8, i.e. it is not jammed yet) and
/// returns the jammed packing (from LAMMPS's exact `write_data`) and the per-atom columns of
/// LAMMPS's final dump, by atom id.
fn jam<const D: usize>(
    target: Target,
    p: &Packing<D>,
    dir: &Path,
) -> (Packing<D>, HashMap<u64, HashMap<String, f64>>) {
    let lmp = lammps(target);
    write_data(&dir.join("in.data"), p, "powerjam contacts test").unwrap();
    let mut params = JamParams::paper(D, 1e-4);
    params.halt_ke = HaltKe::All;
    params.tol_ke = 1e-10;
    let spec = DeckSpec::for_packing(target, params.clone(), NeighborStyle::Multi, p);
    let out = lmp.run(&spec.render().unwrap(), dir, &[], 1).unwrap();
    assert!(
        out.log.contains("Fix halt condition for fix-id stop met"),
        "LAMMPS did not jam the packing within {} steps",
        params.max_steps
    );
    let q: Packing<D> = read_data_dim(&dir.join("jam.data")).unwrap();
    assert_eq!(q.len(), p.len());
    assert!(
        !q.cell.is_orthogonal(),
        "the jammed cell should have tilted"
    );
    (q, dump_columns(&dir.join("jam.dump")))
}

/// Per-atom columns of the last frame of a LAMMPS text dump (read by powerjam's dump reader),
/// keyed by atom id.
fn dump_columns(path: &Path) -> HashMap<u64, HashMap<String, f64>> {
    let frame = read_packing(path, None, None)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let ids: Vec<u64> = powerjam::with_packing!(&frame.packing, p => p.ids.clone());
    ids.iter()
        .enumerate()
        .map(|(k, &id)| {
            let row = frame
                .extra
                .iter()
                .map(|(name, col)| (name.clone(), col[k]))
                .collect();
            (id, row)
        })
        .collect()
}

/// Gaps and overlaps nearest to zero (to explain a disagreement at exact touching).
fn closest_to_touching<const D: usize>(p: &Packing<D>) -> f64 {
    let net = ContactNetwork::compute(p, -1e-6).unwrap();
    net.overlaps()
        .iter()
        .map(|d| d.abs())
        .fold(f64::INFINITY, f64::min)
}

/// Rattler flags from LAMMPS after `tries` sweeps, for each tries in `ks`, on packing `p`.
fn lammps_rattlers_after<const D: usize>(
    p: &Packing<D>,
    zmin: usize,
    ks: &[u32],
    dir: &Path,
) -> Vec<HashMap<u64, bool>> {
    let lmp = lammps(Target::Lammps2024);
    write_data(&dir.join("state.data"), p, "powerjam rattler sweeps").unwrap();
    let dmax = p.diameters.iter().cloned().fold(0.0, f64::max);
    let mut deck = format!(
        "units lj\natom_style sphere\ndimension {D}\nboundary p p p\nread_data state.data\n\
         neighbor 0.3 multi\n\
         neigh_modify delay 0 every 1 check yes collection/interval 2 {:.6} {:.6}\n\
         comm_modify mode multi vel yes reduce/multi\n\
         pair_style gran/hooke 1.0 0.0 0.5 0.0 0.0 0\npair_coeff * *\n",
        (0.5 * dmax).max(1.0),
        dmax * 1.001
    );
    let mut cols = String::new();
    for (k, t) in ks.iter().enumerate() {
        deck.push_str(&format!(
            "compute r{k} all rattlers/atom radius {zmin} {t}\n"
        ));
        cols.push_str(&format!(" c_r{k}"));
    }
    deck.push_str(&format!(
        "dump d all custom 1 sweeps.dump id type diameter x y z{cols}\nrun 0 post no\n"
    ));
    lmp.run(&deck, dir, &[], 1).unwrap();
    let rows = dump_columns(&dir.join("sweeps.dump"));
    (0..ks.len())
        .map(|k| {
            rows.iter()
                .map(|(&id, r)| (id, r[&format!("c_r{k}")] == 1.0))
                .collect()
        })
        .collect()
}

fn check_against_lammps<const D: usize>(p: Packing<D>, name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let (q, lmp_rows) = jam(Target::Lammps2024, &p, dir.path());
    let net = ContactNetwork::compute(&q, 0.0).unwrap();
    let r = Rattlers::compute(&net, D + 1);
    let degrees = net.degrees();
    let touch = closest_to_touching(&q);
    let mut differ = Vec::new();
    for i in 0..q.len() {
        let row = &lmp_rows[&q.ids[i]];
        let theirs = row["c_ratt"] == 1.0;
        if theirs != r.is_rattler(i) || row["c_nc"] as u32 != degrees[i] {
            differ.push((q.ids[i], theirs, r.is_rattler(i), row["c_nc"], degrees[i]));
        }
    }
    assert!(
        differ.is_empty(),
        "{name}: {} particles differ from LAMMPS (id, LAMMPS rattler, ours, LAMMPS contacts, \
         ours): {:?}; nearest pair to touching |δ| = {touch:e}",
        differ.len(),
        &differ[..differ.len().min(10)]
    );
    let stats = PackingStats::compute(&q, &net, &r, 5, &[0.0, 1e-12, 1e-9]).unwrap();
    eprintln!("{name}:\n{}", stats.to_text());
    // a packing jammed at p > 0 has a rigid backbone: at least isostatic, Z_NR near 2d
    assert!(
        r.backbone_count() > q.len() / 2,
        "{name}: backbone too small"
    );
    assert!(
        stats.excess_contacts >= 0,
        "{name}: backbone is hypostatic: N_c,NR = {} < d(N_NR − 1) + 1 = {}",
        stats.contacts_nr,
        stats.isostatic_contacts
    );
    assert!(
        (stats.z_nr - 2.0 * D as f64).abs() < 0.6,
        "{name}: Z_NR = {}",
        stats.z_nr
    );
    // tolerances far below the overlaps (~p_a/k_n) change nothing
    assert_eq!(stats.tolerance_scan[1].rattlers, stats.rattlers);
    assert_eq!(stats.tolerance_scan[2].rattlers, stats.rattlers);

    // the Jacobi sweeps: after K tries LAMMPS has exactly our particles of sweep ≤ K
    let s = r.sweeps();
    assert!(s >= 1, "{name}: some rattlers expected");
    let ks: Vec<u32> = (1..=s + 1).collect();
    let sweeps = lammps_rattlers_after(&q, D + 1, &ks, dir.path());
    for (k, flags) in ks.iter().zip(&sweeps) {
        for i in 0..q.len() {
            let sw = r.sweep_of()[i];
            let ours = sw >= 1 && sw <= *k;
            assert_eq!(
                flags[&q.ids[i]], ours,
                "{name}: particle id {} after {k} tries (our sweep {sw})",
                q.ids[i]
            );
        }
    }

    // the Debian build's contact/atom on the same particles
    let nc = debian_contact_counts(&q, dir.path());
    let differ: Vec<(u64, f64, u32)> = (0..q.len())
        .filter(|&i| nc[&q.ids[i]] as u32 != degrees[i])
        .map(|i| (q.ids[i], nc[&q.ids[i]], degrees[i]))
        .collect();
    assert!(
        differ.is_empty(),
        "{name}: contact counts differ from Debian compute contact/atom (id, LAMMPS, ours): \
         {:?}; nearest pair to touching |δ| = {touch:e}",
        &differ[..differ.len().min(10)]
    );
}

#[test]
fn rattlers_and_contacts_equal_lammps_in_2d() {
    check_against_lammps(dilute::<2>(2.5, 5.0, 300, 0.4, 11), "2d, 300 disks, λ = 5");
}

#[test]
fn rattlers_and_contacts_equal_lammps_in_3d() {
    check_against_lammps(
        dilute::<3>(3.0, 3.0, 300, 0.3, 12),
        "3d, 300 spheres, λ = 3",
    );
}

/// `compute contact/atom` of the Debian build on packing `p`, by atom id.
fn debian_contact_counts<const D: usize>(p: &Packing<D>, dir: &Path) -> HashMap<u64, f64> {
    let lmp = lammps(Target::Lammps2021);
    write_data(&dir.join("state2021.data"), p, "powerjam contact counts").unwrap();
    let dmax = p.diameters.iter().cloned().fold(0.0, f64::max);
    let deck = format!(
        "units lj\natom_style sphere\ndimension {D}\nboundary p p p\nread_data state2021.data\n\
         neighbor 0.3 multi\n\
         neigh_modify delay 0 every 1 check yes collection/interval 2 {:.6} {:.6}\n\
         comm_modify mode multi vel yes reduce/multi\n\
         pair_style gran/hooke 1.0 0.0 0.5 0.0 0.0 0\npair_coeff * *\n\
         compute nc all contact/atom\ndump d all custom 1 nc2021.dump id type diameter x y z c_nc\nrun 0 post no\n",
        (0.5 * dmax).max(1.0),
        dmax * 1.001
    );
    let out = lmp.run(&deck, dir, &[], 1).unwrap();
    assert!(out.log.contains("29 Sep 2021"), "not the Debian build");
    dump_columns(&dir.join("nc2021.dump"))
        .into_iter()
        .map(|(id, r)| (id, r["c_nc"]))
        .collect()
}

/// A two-row strip of disks peels from both ends, one disk per sweep: LAMMPS with fewer tries
/// than sweeps stops part-way, exactly where our sweep numbers say.
#[test]
fn lammps_tries_are_the_peel_sweeps_on_a_long_cascade() {
    use powerjam::{Cell, Vector};
    let m = 30;
    let cell = Cell::<2>::new(Vector::<2>::zeros(), Vector::<2>::new(120.0, 40.0), &[9.0]).unwrap();
    let mut pos = Vec::new();
    for k in 0..m {
        pos.push(Vector::<2>::new(10.0 + k as f64, 20.0));
        pos.push(Vector::<2>::new(10.5 + k as f64, 20.0 + 0.75f64.sqrt()));
    }
    let p = Packing::new(cell, pos, vec![1.01; 2 * m]);
    let net = ContactNetwork::compute(&p, 0.0).unwrap();
    let r = Rattlers::compute(&net, 3);
    assert_eq!(r.count(), 2 * m);
    let s = r.sweeps();
    assert!(s as usize >= m - 1);
    let dir = tempfile::tempdir().unwrap();
    let ks = [1, s / 2, s - 1, s, s + 1];
    let got = lammps_rattlers_after(&p, 3, &ks, dir.path());
    for (k, flags) in ks.iter().zip(&got) {
        let ours = r.sweep_of().iter().filter(|&&w| w >= 1 && w <= *k).count();
        let theirs = flags.values().filter(|&&f| f).count();
        assert_eq!(theirs, ours, "after {k} tries");
        for i in 0..p.len() {
            let w = r.sweep_of()[i];
            assert_eq!(
                flags[&p.ids[i]],
                w <= *k,
                "disk {} after {k} tries",
                p.ids[i]
            );
        }
    }
}
