//! Running a plan. The direct method sums over every vector up to `q_max`, or over a seeded
//! reservoir sample of at most `max_per_bin` per bin; the grid methods transform each folding
//! level (level `f` yields `ρ(f n')`) and take each bin from the level that covers it whole
//! with the most vectors, each shell (no binning) from the lowest level holding it.

use rand::{Rng, SeedableRng};

use super::binning::{self, Edges, Stats};
use super::kernel::Kernel;
use super::nufft::Type1;
use super::plan::plan_k;
use super::result::{alias_warning, pad3};
use super::{dims, direct, Plan, QLattice, SqResult, SqVector, StructureFactor};
use crate::cell::Vector;
use crate::error::Result;
use crate::progress::Progress;

impl StructureFactor {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_direct<const D: usize>(
        &self,
        lat: &QLattice<D>,
        s: &[Vector<D>],
        b: Option<&[f64]>,
        norm: f64,
        q_lo: f64,
        edges: Option<Edges>,
        plan: Plan,
    ) -> Result<SqResult> {
        let sub = lat.with_q_min(q_lo);
        // choose the vectors: all, or a seeded reservoir sample per bin
        let mut chosen: Vec<([i64; D], f64)> = Vec::new();
        match self.max_per_bin {
            None => sub.for_each(|n, q| chosen.push((*n, q))),
            Some(mx) => {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
                // per bin: vectors seen so far and the reservoir
                type Reservoir<const D: usize> = (u64, Vec<([i64; D], f64)>);
                let mut res: std::collections::HashMap<i64, Reservoir<D>> =
                    std::collections::HashMap::new();
                sub.for_each(|n, q| {
                    let key = match &edges {
                        Some(e) => e.index(q) as i64,
                        None => (q.ln() * 1e10).round() as i64,
                    };
                    let slot = res.entry(key).or_insert_with(|| (0, Vec::new()));
                    slot.0 += 1;
                    if slot.1.len() < mx {
                        slot.1.push((*n, q));
                    } else {
                        let j = rng.random_range(0..slot.0);
                        if (j as usize) < mx {
                            slot.1[j as usize] = (*n, q);
                        }
                    }
                });
                let mut keys: Vec<_> = res.keys().cloned().collect();
                keys.sort();
                for k in keys {
                    chosen.extend(res.remove(&k).unwrap().1);
                }
            }
        }
        let ns: Vec<[i64; D]> = chosen.iter().map(|c| c.0).collect();
        let pb = self.progress.then(|| {
            let pb = crate::progress::bar(s.len() as u64, "S(q) direct");
            pb.set_prefix(format!("{} vectors", ns.len()));
            pb
        });
        let rho = direct::rho(s, b, &ns, pb.as_ref().map(|p| p as &dyn Progress));
        if let Some(pb) = pb {
            pb.finish_and_clear();
        }
        let mut res = self.result_shell(D, s.len(), norm, q_lo, plan);
        let vals: Vec<(f64, f64)> = chosen
            .iter()
            .zip(&rho)
            .map(|(c, r)| (c.1, r.norm_sqr() / norm))
            .collect();
        res.bins = match &edges {
            Some(e) => {
                let mut st = vec![Stats::default(); e.len()];
                for &(q, sv) in &vals {
                    st[e.index(q)].add(q, sv, None);
                }
                st.iter()
                    .enumerate()
                    .filter(|(_, x)| x.n > 0)
                    .map(|(i, x)| {
                        let (lo, hi) = e.bounds(i);
                        x.bin(lo, hi, 1)
                    })
                    .collect()
            }
            None => binning::shells(vals.iter().map(|&(q, sv)| (q, sv, None, 1)).collect()),
        };
        res.vectors_used = vals.len() as u64;
        res.levels[0].vectors = vals.len() as u64;
        res.levels[0].bins = res.bins.len();
        if self.keep_vectors {
            res.vectors = Some(
                chosen
                    .iter()
                    .zip(&vals)
                    .map(|(c, v)| SqVector {
                        n: pad3(&c.0),
                        q: v.0,
                        s: v.1,
                        level: 1,
                    })
                    .collect(),
            );
        }
        if let Some(mx) = self.max_per_bin {
            res.warnings.push(format!(
                "direct: at most {mx} vectors per bin, drawn with seed {}",
                self.seed
            ));
        }
        Ok(res)
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_grid<const D: usize, K: Kernel + Clone>(
        &self,
        lat: &QLattice<D>,
        s: &[Vector<D>],
        b: Option<&[f64]>,
        norm: f64,
        q_lo: f64,
        edges: Option<Edges>,
        plan: Plan,
        kern: &K,
    ) -> SqResult {
        let m: [usize; D] = std::array::from_fn(|a| plan.levels[0].grid[a]);
        let ones;
        let c: &[f64] = match b {
            Some(b) => b,
            None => {
                ones = vec![1.0; s.len()];
                &ones
            }
        };
        let nlev = plan.levels.len();
        let covers: Vec<f64> = plan.levels.iter().map(|l| l.q_cover).collect();
        let folds: Vec<u64> = plan.levels.iter().map(|l| l.fold).collect();
        let k: [usize; D] = plan_k(&plan);
        let t1 = Type1::new(k, m, kern.clone());
        let pb = self.progress.then(|| {
            let pb = crate::progress::bar(nlev as u64, "S(q) levels");
            pb.set_prefix(format!("grid {}", dims(&m)));
            pb
        });
        let alias_axis: Vec<Vec<Option<f64>>> = (0..D)
            .map(|a| {
                (0..=k[a])
                    .map(|j| kern.white_noise_alias(j as f64 / m[a] as f64))
                    .collect()
            })
            .collect();
        let nbins = edges.as_ref().map_or(0, |e| e.len());
        let mut per_level: Vec<Vec<Stats>> = vec![vec![Stats::default(); nbins]; nlev];
        let mut shell_items: Vec<(f64, f64, Option<f64>, u64)> = Vec::new();
        // candidate vectors per level: (vector, bin)
        let mut kept: Vec<Vec<(SqVector, usize)>> = vec![Vec::new(); nlev];
        let mut counted = vec![0u64; nlev];
        for (li, &f) in folds.iter().enumerate() {
            let modes = t1.execute(s, c, f);
            let cover = covers[li];
            let prev = if li == 0 { 0.0 } else { covers[li - 1] };
            modes.for_each_half(|n1, rho| {
                let q = f as f64 * lat.q(n1);
                if q < q_lo * (1.0 - 1e-12) || q > self.q_max * (1.0 + 1e-12) || q >= cover {
                    return;
                }
                // shells come from the lowest level holding them
                if edges.is_none() && q < prev {
                    return;
                }
                let sv = rho.norm_sqr() / norm;
                let alias = alias_axis[0][0].map(|_| {
                    (0..D)
                        .map(|a| alias_axis[a][n1[a].unsigned_abs() as usize].unwrap_or(1.0))
                        .product::<f64>()
                        - 1.0
                });
                counted[li] += 1;
                let bin = match &edges {
                    Some(e) => {
                        let i = e.index(q);
                        per_level[li][i].add(q, sv, alias);
                        i
                    }
                    None => {
                        shell_items.push((q, sv, alias, f));
                        0
                    }
                };
                if self.keep_vectors {
                    let n: [i64; D] = std::array::from_fn(|a| n1[a] * f as i64);
                    kept[li].push((
                        SqVector {
                            n: pad3(&n),
                            q,
                            s: sv,
                            level: f,
                        },
                        bin,
                    ));
                }
            });
            if let Some(pb) = &pb {
                pb.inc(1);
            }
        }
        if let Some(pb) = pb {
            pb.finish_and_clear();
        }
        let mut res = self.result_shell(D, s.len(), norm, q_lo, plan);
        for (li, l) in res.levels.iter_mut().enumerate() {
            l.vectors = counted[li];
        }
        let mut vectors_out: Vec<SqVector> = Vec::new();
        match &edges {
            Some(e) => {
                for i in 0..e.len() {
                    let (lo, hi) = e.bounds(i);
                    // levels covering the whole bin; the one with the most vectors wins
                    let mut best: Option<usize> = None;
                    for li in 0..nlev {
                        if hi >= covers[li] * (1.0 - 1e-12) || per_level[li][i].n == 0 {
                            continue;
                        }
                        if best.map_or(true, |bl| per_level[li][i].n > per_level[bl][i].n) {
                            best = Some(li);
                        }
                    }
                    if let Some(li) = best {
                        res.bins.push(per_level[li][i].bin(lo, hi, folds[li]));
                        res.levels[li].bins += 1;
                        if self.keep_vectors {
                            vectors_out.extend(
                                kept[li]
                                    .iter()
                                    .filter(|(_, bi)| *bi == i)
                                    .map(|(v, _)| v.clone()),
                            );
                        }
                    }
                }
            }
            None => {
                res.bins = binning::shells(shell_items);
                for bn in &res.bins {
                    if let Some(li) = folds.iter().position(|&f| f == bn.level) {
                        res.levels[li].bins += 1;
                    }
                }
                if self.keep_vectors {
                    vectors_out = kept.into_iter().flatten().map(|(v, _)| v).collect();
                }
            }
        }
        res.vectors_used = res.bins.iter().map(|b| b.count).sum();
        if self.keep_vectors {
            res.vectors = Some(vectors_out);
        }
        if let Some(warn) = alias_warning(self.method, &res.bins) {
            res.warnings.push(warn);
        }
        res
    }
}
