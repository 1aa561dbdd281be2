//! Rattlers: the complement of the `zmin`-core of the contact graph, by one worklist peel.

use super::ContactNetwork;
use crate::error::{Error, Result};
use crate::packing::Packing;

/// Rattlers: particles outside the `zmin`-core of the contact graph.
#[derive(Clone, Debug)]
pub struct Rattlers {
    zmin: usize,
    flags: Vec<bool>,
    /// Jacobi sweep in which each rattler would be flagged (1-based); 0 for non-rattlers.
    sweep: Vec<u32>,
    /// Contacts of each particle with non-rattlers.
    backbone_degree: Vec<u32>,
    count: usize,
    backbone_contacts: usize,
    sweeps: u32,
}

impl Rattlers {
    /// Peels the network: repeatedly removes particles with fewer than `zmin` contacts among
    /// the particles not yet removed (`zmin = d + 1` for frictionless spheres).
    pub fn compute(network: &ContactNetwork, zmin: usize) -> Self {
        let n = network.len();
        let mut live: Vec<u32> = network.degrees();
        let z = zmin as u32;
        let mut removed = vec![false; n];
        let mut sweep = vec![0u32; n];
        let mut queue: Vec<u32> = Vec::new();
        for i in 0..n {
            if live[i] < z {
                removed[i] = true;
                sweep[i] = 1;
                queue.push(i as u32);
            }
        }
        // FIFO over a growing vector: sweeps come out in non-decreasing order, so a particle
        // whose live count first drops below zmin while its neighbour of sweep s is removed
        // would be flagged by LAMMPS in sweep s + 1.
        let mut head = 0;
        while head < queue.len() {
            let i = queue[head] as usize;
            head += 1;
            for &j in network.neighbors(i) {
                let j = j as usize;
                if removed[j] {
                    continue;
                }
                live[j] -= 1;
                if live[j] < z {
                    removed[j] = true;
                    sweep[j] = sweep[i] + 1;
                    queue.push(j as u32);
                }
            }
        }
        let backbone_degree: Vec<u32> = (0..n)
            .map(|i| {
                network
                    .neighbors(i)
                    .iter()
                    .filter(|&&j| !removed[j as usize])
                    .count() as u32
            })
            .collect();
        let backbone_contacts = network
            .pairs()
            .iter()
            .filter(|p| !removed[p[0] as usize] && !removed[p[1] as usize])
            .count();
        let sweeps = sweep.iter().copied().max().unwrap_or(0);
        Rattlers {
            zmin,
            count: queue.len(),
            flags: removed,
            sweep,
            backbone_degree,
            backbone_contacts,
            sweeps,
        }
    }

    /// The threshold used.
    pub fn zmin(&self) -> usize {
        self.zmin
    }
    /// `true` for rattlers, per particle.
    pub fn flags(&self) -> &[bool] {
        &self.flags
    }
    /// Is particle `i` a rattler?
    pub fn is_rattler(&self, i: usize) -> bool {
        self.flags[i]
    }
    /// Number of rattlers.
    pub fn count(&self) -> usize {
        self.count
    }
    /// Number of non-rattlers `N_NR`.
    pub fn backbone_count(&self) -> usize {
        self.flags.len() - self.count
    }
    /// Contacts among non-rattlers `N_c,NR`.
    pub fn backbone_contacts(&self) -> usize {
        self.backbone_contacts
    }
    /// Contacts of each particle with non-rattlers (≥ zmin for every non-rattler).
    pub fn backbone_degrees(&self) -> &[u32] {
        &self.backbone_degree
    }
    /// The Jacobi sweep (LAMMPS "try") in which each rattler is flagged, 1-based; 0 for
    /// non-rattlers. After `k` sweeps LAMMPS has flagged exactly the particles with
    /// `1 ≤ sweep ≤ k`.
    pub fn sweep_of(&self) -> &[u32] {
        &self.sweep
    }
    /// Number of Jacobi sweeps that flag something: `compute rattlers/atom ... N` converges
    /// silently only with `N > sweeps()` (its last sweep must find no change).
    pub fn sweeps(&self) -> u32 {
        self.sweeps
    }
}

/// Rattler flags of `packing` (true = rattler) with contacts `δ > 0` and the threshold
/// `zmin` (`None` = `d + 1`).
pub fn rattler_flags<const D: usize>(p: &Packing<D>, zmin: Option<usize>) -> Result<Vec<bool>> {
    let net = ContactNetwork::compute(p, 0.0)?;
    Ok(Rattlers::compute(&net, zmin.unwrap_or(D + 1)).flags)
}

/// Rattler flags a dump already carries: the first per-atom column whose name contains
/// `ratt` (case-insensitive; LAMMPS `compute rattlers/atom` output is usually dumped as
/// `c_rattlers`), as `(name, is_rattler)` with every non-zero value a rattler. `None` when no
/// column is named so; an error names the column and the atom when a value is not finite.
pub fn rattler_column(extra: &[(String, Vec<f64>)]) -> Result<Option<(String, Vec<bool>)>> {
    let Some((name, col)) = extra
        .iter()
        .find(|(n, _)| n.to_ascii_lowercase().contains("ratt"))
    else {
        return Ok(None);
    };
    if let Some(i) = col.iter().position(|v| !v.is_finite()) {
        return Err(Error::Param(format!(
            "rattler flag column {name} has the non-finite value {} at atom {} (row {} of the \
             frame)",
            col[i],
            i + 1,
            i + 1
        )));
    }
    Ok(Some((
        name.clone(),
        col.iter().map(|&v| v != 0.0).collect(),
    )))
}
