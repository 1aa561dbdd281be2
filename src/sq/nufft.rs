//! Type-1 non-uniform FFT of real strengths on the unit torus.
//!
//! Given reduced coordinates `s_j ∈ [0, 1)ᵈ` and real strengths `c_j`, [`Type1::execute`]
//! returns `ρ(n) = Σ_j c_j e^{−2πi n·s_j}` for every `|n_a| ≤ k_a` in the half space that a
//! structure factor needs (the other half is the complex conjugate). The cell never enters:
//! `q · r = 2π n · s` makes the triclinic problem a cubic one in `s` (see [`super::lattice`]).
//!
//! The steps, each chosen for the sizes of a jammed packing (10⁶–10⁷ points, 10⁷–10⁸ nodes):
//! 1. **Sort into tiles.** Grid coordinates `x = m · frac(f s)` (`f` the folding level, see
//!    [`super::fold`]) are bucketed into tiles of ~16³ (3d) or ~64² (2d) nodes by a parallel
//!    counting sort, so the points of one tile are contiguous in memory.
//! 2. **Spread.** Each tile is spread into a small private buffer padded by half a kernel width,
//!    so the inner loops are contiguous and never wrap; the buffer is then added into the
//!    periodic fine grid. Tiles are processed in `2ᵈ` colour passes (by the parity of their
//!    tile index per axis); two tiles of one colour are at least one whole tile (≥ 2 pads)
//!    apart along some axis, so their padded regions are disjoint and the passes need no
//!    atomics and no per-thread copies of the grid. Kernel weights are evaluated per axis
//!    (`d·w` polynomial evaluations per point) and combined as a tensor product.
//! 3. **Pruned FFT.** A real-to-complex FFT along the last axis gives exactly the half space
//!    `n_last ≥ 0` and halves the work; only the `k_last + 1` needed columns are kept, then
//!    only the `2k_a + 1` needed rows after each further axis, so later passes shrink.
//! 4. **Deconvolve** the kept modes by `Π_a ψ̂(n_a / m_a)`.

use std::marker::PhantomData;

use rayon::prelude::*;
use realfft::RealFftPlanner;
use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;

use super::kernel::{Kernel, MAX_WIDTH};
use super::lattice::in_half_space;
use crate::cell::Vector;

/// Target tile edge (grid nodes) in 3d and 2d.
const TILE_3D: usize = 32;
const TILE_2D: usize = 64;
/// FFT lines gathered per task in the strided passes.
const LINES: usize = 16;

/// Raw view of a slice for writes that are disjoint by construction across threads.
struct SharedMut<'a, T> {
    ptr: *mut T,
    len: usize,
    _life: PhantomData<&'a mut [T]>,
}
unsafe impl<T: Send> Send for SharedMut<'_, T> {}
unsafe impl<T: Send> Sync for SharedMut<'_, T> {}

impl<'a, T> SharedMut<'a, T> {
    fn new(s: &'a mut [T]) -> Self {
        SharedMut {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _life: PhantomData,
        }
    }
    /// # Safety
    /// No other thread may read or write index `i` while the reference lives.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    unsafe fn at(&self, i: usize) -> &mut T {
        debug_assert!(i < self.len);
        &mut *self.ptr.add(i)
    }
}

/// The modes `|n_a| ≤ k_a`, `n_last ≥ 0`, of one transform.
#[derive(Clone, Debug)]
pub struct Modes<const D: usize> {
    k: [usize; D],
    shape: [usize; D],
    data: Vec<Complex64>,
}

impl<const D: usize> Modes<D> {
    /// Half-widths `k_a` of the box of modes.
    pub fn k(&self) -> [usize; D] {
        self.k
    }

    fn index(&self, n: &[i64; D]) -> usize {
        let mut idx = 0usize;
        for a in 0..D {
            let j = if a + 1 == D {
                n[a] as usize
            } else {
                (n[a] + self.k[a] as i64) as usize
            };
            idx = idx * self.shape[a] + j;
        }
        idx
    }

    /// `ρ(n)` for any `n` in the box (`ρ(−n) = ρ(n)*`), `None` outside it.
    pub fn get(&self, n: &[i64; D]) -> Option<Complex64> {
        if (0..D).any(|a| n[a].unsigned_abs() as usize > self.k[a]) {
            return None;
        }
        if n[D - 1] < 0 {
            let m: [i64; D] = std::array::from_fn(|a| -n[a]);
            return Some(self.data[self.index(&m)].conj());
        }
        Some(self.data[self.index(n)])
    }

    /// Calls `f(n, ρ(n))` for every non-zero `n` of the box in the half space.
    pub fn for_each_half(&self, mut f: impl FnMut(&[i64; D], Complex64)) {
        let mut n = [0i64; D];
        for (flat, v) in self.data.iter().enumerate() {
            let mut r = flat;
            for a in (0..D).rev() {
                let j = r % self.shape[a];
                r /= self.shape[a];
                n[a] = if a + 1 == D {
                    j as i64
                } else {
                    j as i64 - self.k[a] as i64
                };
            }
            if in_half_space(&n) {
                f(&n, *v);
            }
        }
    }
}

/// A type-1 transform onto the modes `|n_a| ≤ k_a` with a fine grid of `m_a` nodes per axis.
pub struct Type1<const D: usize, K: Kernel> {
    k: [usize; D],
    m: [usize; D],
    kernel: K,
}

impl<const D: usize, K: Kernel> Type1<D, K> {
    /// A transform; `m_a > 2 k_a` so that every kept mode is below the grid's Nyquist index.
    pub fn new(k: [usize; D], m: [usize; D], kernel: K) -> Self {
        for a in 0..D {
            assert!(
                m[a] > 2 * k[a],
                "grid {} too small for modes ±{}",
                m[a],
                k[a]
            );
        }
        Type1 { k, m, kernel }
    }

    pub fn kernel(&self) -> &K {
        &self.kernel
    }
    pub fn grid(&self) -> [usize; D] {
        self.m
    }
    pub fn modes(&self) -> [usize; D] {
        self.k
    }

    /// Peak memory of [`Type1::execute`] for `n_points` points, in bytes (the inputs excluded).
    pub fn memory_bytes(&self, n_points: usize) -> u64 {
        let grid: u64 = self.m.iter().map(|&v| v as u64).product::<u64>() * 8;
        let mut shape: [u64; D] = std::array::from_fn(|a| self.m[a] as u64);
        shape[D - 1] = self.k[D - 1] as u64 + 1;
        let mut stage = shape.iter().product::<u64>() * 16;
        let points = n_points as u64 * ((D as u64 + 1) * 8 + 4);
        let tiles = Tiles::<D>::new(self.m, pad_for(self.kernel.width()));
        let local = tiles.max_local() as u64 * 8 * rayon::current_num_threads() as u64;
        let mut peak = (points + grid + local).max(grid + stage);
        for a in (0..D - 1).rev() {
            let before = stage;
            shape[a] = 2 * self.k[a] as u64 + 1;
            stage = shape.iter().product::<u64>() * 16;
            peak = peak.max(before + stage);
        }
        peak
    }

    /// `ρ(n') = Σ_j c_j e^{−2πi n'·frac(fold·s_j)}` on the box of modes. With `fold = f` this is
    /// `ρ(f n')` of the original points.
    pub fn execute(&self, s: &[Vector<D>], c: &[f64], fold: u64) -> Modes<D> {
        assert_eq!(s.len(), c.len());
        let grid = self.spread(s, c, fold);
        let mut data = fft_pruned(grid, self.m, self.k);
        let mut shape = [0usize; D];
        for a in 0..D {
            shape[a] = if a + 1 == D {
                self.k[a] + 1
            } else {
                2 * self.k[a] + 1
            };
        }
        self.deconvolve(&mut data, &shape);
        Modes {
            k: self.k,
            shape,
            data,
        }
    }

    fn deconvolve(&self, data: &mut [Complex64], shape: &[usize; D]) {
        let inv: Vec<Vec<f64>> = (0..D)
            .map(|a| {
                (0..shape[a])
                    .map(|j| {
                        let kk = if a + 1 == D {
                            j as f64
                        } else {
                            j as f64 - self.k[a] as f64
                        };
                        1.0 / self.kernel.fourier(kk / self.m[a] as f64)
                    })
                    .collect()
            })
            .collect();
        let row = shape[D - 1];
        data.par_chunks_mut(row).enumerate().for_each(|(r, chunk)| {
            // product over the leading axes of this row
            let mut f = 1.0;
            let mut rem = r;
            for a in (0..D - 1).rev() {
                f *= inv[a][rem % shape[a]];
                rem /= shape[a];
            }
            for (v, g) in chunk.iter_mut().zip(&inv[D - 1]) {
                *v *= f * g;
            }
        });
    }

    fn spread(&self, s: &[Vector<D>], c: &[f64], fold: u64) -> Vec<f64> {
        let w = self.kernel.width();
        let pad = pad_for(w);
        let tiles = Tiles::<D>::new(self.m, pad);
        let sorted = tiles.sort(s, c, fold);
        let total: usize = self.m.iter().product();
        let mut grid = vec![0.0f64; total];
        {
            let shared = SharedMut::new(&mut grid);
            let by_colour = tiles.by_colour(&sorted.offsets);
            for list in &by_colour {
                list.par_iter().for_each_init(
                    || vec![0.0f64; tiles.max_local()],
                    |buf, &t| {
                        let r = sorted.offsets[t]..sorted.offsets[t + 1];
                        let dims = tiles.local_dims(t);
                        let used: usize = dims.iter().product();
                        let local = &mut buf[..used];
                        local.fill(0.0);
                        spread_tile::<D, K>(
                            &self.kernel,
                            &tiles,
                            t,
                            &dims,
                            &sorted.x[r.clone()],
                            &sorted.c[r],
                            local,
                        );
                        // SAFETY: tiles of one colour have disjoint padded regions (module doc)
                        unsafe { tiles.add_into(t, &dims, local, &shared) };
                    },
                );
            }
        }
        grid
    }
}

fn pad_for(w: usize) -> usize {
    w / 2 + 2
}

/// Spreads the points of tile `t` into its padded local buffer.
fn spread_tile<const D: usize, K: Kernel>(
    kernel: &K,
    tiles: &Tiles<D>,
    t: usize,
    dims: &[usize; D],
    xs: &[[f64; D]],
    cs: &[f64],
    local: &mut [f64],
) {
    let w = kernel.width();
    let coords = tiles.coords(t);
    let origin: [i64; D] =
        std::array::from_fn(|a| tiles.start(a, coords[a]) as i64 - tiles.pad as i64);
    let mut stride = [1usize; D];
    for a in (0..D - 1).rev() {
        stride[a] = stride[a + 1] * dims[a + 1];
    }
    let mut wts = [[0.0f64; MAX_WIDTH]; D];
    let mut off = [0usize; D];
    for (x, &c) in xs.iter().zip(cs) {
        for a in 0..D {
            let l0 = kernel.weights(x[a], &mut wts[a]);
            let o = l0 - origin[a];
            debug_assert!(
                o >= 0 && o as usize + w <= dims[a],
                "point outside its tile"
            );
            off[a] = o as usize;
        }
        let wts: &[[f64; MAX_WIDTH]] = &wts;
        let off: &[usize] = &off;
        let stride: &[usize] = &stride;
        match D {
            2 => {
                let k1 = &wts[1][..w];
                for i0 in 0..w {
                    let v = c * wts[0][i0];
                    let base = (off[0] + i0) * stride[0] + off[1];
                    let row = &mut local[base..base + w];
                    for (r, &k) in row.iter_mut().zip(k1) {
                        *r += v * k;
                    }
                }
            }
            3 => {
                let k2 = &wts[2][..w];
                for i0 in 0..w {
                    let v0 = c * wts[0][i0];
                    let b0 = (off[0] + i0) * stride[0] + off[2];
                    for i1 in 0..w {
                        let v = v0 * wts[1][i1];
                        let base = b0 + (off[1] + i1) * stride[1];
                        let row = &mut local[base..base + w];
                        for (r, &k) in row.iter_mut().zip(k2) {
                            *r += v * k;
                        }
                    }
                }
            }
            _ => unreachable!("2d and 3d only"),
        }
    }
}

/// Points sorted by tile: grid coordinates, strengths, and each tile's range.
struct Sorted<const D: usize> {
    x: Vec<[f64; D]>,
    c: Vec<f64>,
    offsets: Vec<usize>,
}

/// The partition of the fine grid into tiles: `n_a` tiles per axis (1, 2 or an even number),
/// tile `t` spanning `[⌊t m/n⌋, ⌊(t+1) m/n⌋)`.
struct Tiles<const D: usize> {
    n: [usize; D],
    m: [usize; D],
    pad: usize,
}

impl<const D: usize> Tiles<D> {
    fn new(m: [usize; D], pad: usize) -> Self {
        let target = if D == 3 { TILE_3D } else { TILE_2D }.max(2 * pad);
        let n = std::array::from_fn(|a| {
            let k = 2 * (m[a] / (2 * target));
            k.max(1)
        });
        Tiles { n, m, pad }
    }

    fn total(&self) -> usize {
        self.n.iter().product()
    }
    fn start(&self, a: usize, t: usize) -> usize {
        t * self.m[a] / self.n[a]
    }
    fn coords(&self, t: usize) -> [usize; D] {
        let mut c = [0usize; D];
        let mut r = t;
        for a in (0..D).rev() {
            c[a] = r % self.n[a];
            r /= self.n[a];
        }
        c
    }
    fn local_dims(&self, t: usize) -> [usize; D] {
        let c = self.coords(t);
        std::array::from_fn(|a| self.start(a, c[a] + 1) - self.start(a, c[a]) + 2 * self.pad)
    }
    fn max_local(&self) -> usize {
        (0..D)
            .map(|a| self.m[a].div_ceil(self.n[a]) + 2 * self.pad)
            .product()
    }

    #[inline]
    fn grid_coords(&self, s: &Vector<D>, fold: f64) -> [f64; D] {
        std::array::from_fn(|a| {
            let v = s[a] * fold;
            let mut fr = v - super::kernel::floor(v);
            if fr >= 1.0 {
                fr = 0.0;
            }
            let x = fr * self.m[a] as f64;
            if x >= self.m[a] as f64 {
                0.0
            } else {
                x
            }
        })
    }

    #[inline]
    fn tile_of(&self, x: &[f64; D]) -> usize {
        let mut t = 0usize;
        for a in 0..D {
            let i = ((x[a] * self.n[a] as f64 / self.m[a] as f64) as usize).min(self.n[a] - 1);
            t = t * self.n[a] + i;
        }
        t
    }

    /// Parallel counting sort of the points by tile.
    fn sort(&self, s: &[Vector<D>], c: &[f64], fold: u64) -> Sorted<D> {
        let n = s.len();
        let nt = self.total();
        let f = fold as f64;
        let chunk = (n / (4 * rayon::current_num_threads()).max(1)).max(1 << 14);
        let tid: Vec<u32> = s
            .par_iter()
            .map(|p| self.tile_of(&self.grid_coords(p, f)) as u32)
            .collect();
        let hist: Vec<Vec<usize>> = tid
            .par_chunks(chunk)
            .map(|ch| {
                let mut h = vec![0usize; nt];
                for &t in ch {
                    h[t as usize] += 1;
                }
                h
            })
            .collect();
        // chunk j writes tile t at starts[j][t] onward
        let mut starts = vec![vec![0usize; nt]; hist.len()];
        let mut offsets = vec![0usize; nt + 1];
        let mut run = 0usize;
        for t in 0..nt {
            offsets[t] = run;
            for (j, h) in hist.iter().enumerate() {
                starts[j][t] = run;
                run += h[t];
            }
        }
        offsets[nt] = run;
        drop(hist);
        let mut xs = vec![[0.0f64; D]; n];
        let mut cs = vec![0.0f64; n];
        {
            let xs_w = SharedMut::new(&mut xs);
            let cs_w = SharedMut::new(&mut cs);
            tid.par_chunks(chunk)
                .zip(starts.par_iter_mut())
                .enumerate()
                .for_each(|(j, (ch, st))| {
                    let base = j * chunk;
                    for (i, &t) in ch.iter().enumerate() {
                        let dst = st[t as usize];
                        st[t as usize] += 1;
                        // SAFETY: each chunk owns its own range of every tile's slots
                        unsafe {
                            *xs_w.at(dst) = self.grid_coords(&s[base + i], f);
                            *cs_w.at(dst) = c[base + i];
                        }
                    }
                });
        }
        Sorted {
            x: xs,
            c: cs,
            offsets,
        }
    }

    /// Non-empty tiles grouped by colour (parity of the tile index along each axis).
    fn by_colour(&self, offsets: &[usize]) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new(); 1 << D];
        for t in 0..self.total() {
            if offsets[t + 1] > offsets[t] {
                let c = self.coords(t);
                let colour = (0..D).fold(0usize, |acc, a| acc | ((c[a] & 1) << a));
                out[colour].push(t);
            }
        }
        out
    }

    /// Adds a tile's padded local buffer into the periodic grid.
    ///
    /// # Safety
    /// No other thread may touch the grid nodes of this tile's padded region meanwhile.
    unsafe fn add_into(
        &self,
        t: usize,
        dims: &[usize; D],
        local: &[f64],
        grid: &SharedMut<'_, f64>,
    ) {
        let c = self.coords(t);
        let maps: Vec<Vec<usize>> = (0..D - 1)
            .map(|a| {
                let o = self.start(a, c[a]) as i64 - self.pad as i64;
                let m = self.m[a] as i64;
                (0..dims[a])
                    .map(|i| (o + i as i64).rem_euclid(m) as usize)
                    .collect()
            })
            .collect();
        // the last axis wraps at most twice: split each row into contiguous segments
        let ml = self.m[D - 1];
        let o =
            (self.start(D - 1, c[D - 1]) as i64 - self.pad as i64).rem_euclid(ml as i64) as usize;
        let last = dims[D - 1];
        let mut segments: Vec<(usize, usize, usize)> = Vec::new(); // (local, global, len)
        let mut i = 0;
        while i < last {
            let g = (o + i) % ml;
            let len = (last - i).min(ml - g);
            segments.push((i, g, len));
            i += len;
        }
        let mut gstride = [1usize; D];
        for a in (0..D - 1).rev() {
            gstride[a] = gstride[a + 1] * self.m[a + 1];
        }
        let rows = local.len() / last;
        let mut idx = [0usize; D];
        for r in 0..rows {
            let lrow = &local[r * last..(r + 1) * last];
            let mut base = 0usize;
            for a in 0..D - 1 {
                base += maps[a][idx[a]] * gstride[a];
            }
            for &(l, g, len) in &segments {
                let dst = std::slice::from_raw_parts_mut(grid.ptr.add(base + g), len);
                debug_assert!(base + g + len <= grid.len);
                for (d, v) in dst.iter_mut().zip(&lrow[l..l + len]) {
                    *d += *v;
                }
            }
            // odometer over the leading axes
            for a in (0..D - 1).rev() {
                idx[a] += 1;
                if idx[a] < dims[a] {
                    break;
                }
                idx[a] = 0;
            }
        }
    }
}

/// FFT of the real grid keeping only the modes `|n_a| ≤ k_a`, `n_last ≥ 0`.
fn fft_pruned<const D: usize>(mut grid: Vec<f64>, m: [usize; D], k: [usize; D]) -> Vec<Complex64> {
    let last = D - 1;
    let ml = m[last];
    let kl = k[last] + 1;
    let rows = grid.len() / ml;
    let mut cur = vec![Complex64::default(); rows * kl];
    let r2c = RealFftPlanner::<f64>::new().plan_fft_forward(ml);
    grid.par_chunks_mut(ml)
        .zip(cur.par_chunks_mut(kl))
        .for_each_init(
            || (r2c.make_output_vec(), r2c.make_scratch_vec()),
            |(out, scratch), (row, dst)| {
                r2c.process_with_scratch(row, out, scratch)
                    .expect("buffer lengths match the plan");
                dst.copy_from_slice(&out[..kl]);
            },
        );
    drop(grid);
    let mut shape = m;
    shape[last] = kl;
    for a in (0..last).rev() {
        cur = fft_axis(&cur, &shape, a, k[a]);
        shape[a] = 2 * k[a] + 1;
    }
    cur
}

/// Complex FFT along axis `a`, keeping output indices `−keep..=keep` (stored from 0).
fn fft_axis<const D: usize>(
    input: &[Complex64],
    shape: &[usize; D],
    a: usize,
    keep: usize,
) -> Vec<Complex64> {
    let len = shape[a];
    let outer: usize = shape[..a].iter().product();
    let inner: usize = shape[a + 1..].iter().product();
    let nk = 2 * keep + 1;
    let mut out = vec![Complex64::default(); outer * nk * inner];
    let fft = FftPlanner::<f64>::new().plan_fft_forward(len);
    let items: Vec<(usize, usize)> = (0..outer)
        .flat_map(|o| (0..inner).step_by(LINES).map(move |i| (o, i)))
        .collect();
    let src_of: Vec<usize> = (0..nk)
        .map(|j| (j as i64 - keep as i64).rem_euclid(len as i64) as usize)
        .collect();
    {
        let dst = SharedMut::new(&mut out);
        items.par_iter().for_each_init(
            || {
                (
                    vec![Complex64::default(); LINES * len],
                    vec![Complex64::default(); fft.get_inplace_scratch_len()],
                )
            },
            |(buf, scratch), &(o, i0)| {
                let nb = LINES.min(inner - i0);
                let base_in = o * len * inner;
                for l in 0..len {
                    let row = &input[base_in + l * inner + i0..][..nb];
                    for (b, v) in row.iter().enumerate() {
                        buf[b * len + l] = *v;
                    }
                }
                fft.process_with_scratch(&mut buf[..nb * len], scratch);
                let base_out = o * nk * inner;
                for (j, &src) in src_of.iter().enumerate() {
                    for b in 0..nb {
                        // SAFETY: (o, i0..i0+nb) lines are written by this task only
                        unsafe { *dst.at(base_out + j * inner + i0 + b) = buf[b * len + src] };
                    }
                }
            },
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::direct;
    use super::super::kernel::{BSpline, EsKernel};
    use super::*;
    use nalgebra::{Vector2, Vector3};
    use rand::{Rng, SeedableRng};

    fn check<const D: usize>(s: &[Vector<D>], c: &[f64], k: [usize; D], tol: f64, fold: u64) {
        let m: [usize; D] = std::array::from_fn(|a| (2 * (2 * k[a] + 1)).max(24));
        let t = Type1::new(k, m, EsKernel::for_tolerance(tol, 2.0));
        let modes = t.execute(s, c, fold);
        let mut ns = Vec::new();
        modes.for_each_half(|n, _| ns.push(*n));
        let folded: Vec<[i64; D]> = ns
            .iter()
            .map(|n| std::array::from_fn(|a| n[a] * fold as i64))
            .collect();
        let exact = direct::rho(s, Some(c), &folded, None);
        let norm: f64 = c.iter().map(|v| v.abs()).sum();
        let mut worst = 0.0f64;
        for (n, e) in ns.iter().zip(&exact) {
            let got = modes.get(n).unwrap();
            worst = worst.max((got - e).norm() / norm);
            // the conjugate half comes back too
            let minus: [i64; D] = std::array::from_fn(|a| -n[a]);
            assert!((modes.get(&minus).unwrap() - got.conj()).norm() < 10.0 * tol * norm);
        }
        assert!(worst < 10.0 * tol, "tol {tol} fold {fold}: error {worst:e}");
    }

    #[test]
    fn type1_matches_direct_sums_3d_and_2d() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let s3: Vec<Vector3<f64>> = (0..500)
            .map(|_| Vector3::new(rng.random(), rng.random(), rng.random()))
            .collect();
        let c3: Vec<f64> = (0..500).map(|_| rng.random_range(0.5..2.0)).collect();
        for tol in [1e-3, 1e-6, 1e-10] {
            check(&s3, &c3, [6, 5, 7], tol, 1);
            check(&s3, &c3, [6, 5, 7], tol, 3);
        }
        let s2: Vec<Vector2<f64>> = (0..800)
            .map(|_| Vector2::new(rng.random(), rng.random()))
            .collect();
        let c2 = vec![1.0; 800];
        for tol in [1e-4, 1e-9] {
            check(&s2, &c2, [20, 13], tol, 1);
            check(&s2, &c2, [20, 13], tol, 4);
        }
    }

    #[test]
    fn many_tiles_and_points_on_tile_edges() {
        // points exactly on tile and cell boundaries, a grid with several tiles per axis
        let mut s = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                s.push(Vector2::new(i as f64 / 40.0, j as f64 / 40.0));
            }
        }
        s.push(Vector2::new(1.0 - 1e-17, 0.999_999_999_999));
        let c = vec![1.0; s.len()];
        let k = [60, 60];
        let m = [288, 250];
        let t = Type1::new(k, m, EsKernel::for_tolerance(1e-8, 2.0));
        assert!(Tiles::<2>::new(m, pad_for(t.kernel().width())).total() > 4);
        let modes = t.execute(&s, &c, 1);
        let ns = vec![[0i64, 40], [40, 0], [40, 40], [3, 7], [-13, 1], [59, 60]];
        let exact = direct::rho(&s, None, &ns, None);
        for (n, e) in ns.iter().zip(exact) {
            assert!(
                (modes.get(n).unwrap() - e).norm() < 1e-6 * s.len() as f64,
                "{n:?}"
            );
        }
    }

    #[test]
    fn cic_is_exact_at_low_modes_only() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let s: Vec<Vector3<f64>> = (0..3000)
            .map(|_| Vector3::new(rng.random(), rng.random(), rng.random()))
            .collect();
        let c = vec![1.0; s.len()];
        let k = [15, 15, 15];
        let t = Type1::new(k, [32, 32, 32], BSpline::cic());
        let modes = t.execute(&s, &c, 1);
        let ns = vec![[1i64, 0, 0], [15, 15, 15]];
        let e = direct::rho(&s, None, &ns, None);
        let low = (modes.get(&ns[0]).unwrap().norm_sqr() - e[0].norm_sqr()).abs() / 3000.0;
        let high = (modes.get(&ns[1]).unwrap().norm_sqr() - e[1].norm_sqr()).abs() / 3000.0;
        assert!(low < 0.2, "{low}");
        assert!(high > low, "{high} vs {low}");
    }

    #[test]
    fn memory_estimate_counts_the_grid() {
        let t = Type1::new(
            [63, 63, 63],
            [256, 256, 256],
            EsKernel::for_tolerance(1e-6, 2.0),
        );
        let b = t.memory_bytes(1_000_000);
        assert!(b >= 256u64.pow(3) * 8);
        assert!(b < 256u64.pow(3) * 8 * 3);
    }
}
