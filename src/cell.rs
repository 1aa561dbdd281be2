//! The periodic triclinic cell, in LAMMPS's convention.
//!
//! A cell is an origin `lo` and an upper-triangular matrix `H` whose columns are the cell
//! vectors `a = (lx, 0, 0)`, `b = (xy, ly, 0)`, `c = (xz, yz, lz)`. A point `r` has reduced
//! coordinates `s = H⁻¹ (r − lo)`, in `[0, 1)ᵈ` inside the cell. Reciprocal vectors are the rows
//! of `2π H⁻¹`, so `q = 2π H⁻ᵀ n` and `q · r = 2π n · s` (the paper's appendix).
//!
//! Two facts drive the design:
//! * The minimum image obtained by rounding reduced coordinates is exact when the true nearest
//!   image is closer than half the smallest *perpendicular* width of the cell, not half the
//!   smallest length. Tilting squeezes that width.
//! * A tilt can exceed half the box (LAMMPS allows it with `flip no`, as our 3d decks use). The
//!   same lattice then has a size-reduced basis with `|tilt| ≤ l/2`; minimum images and binning
//!   use that basis, while positions, image flags and output keep the user's basis.
//!
//! In 2d the cell is a `Cell<2>` with the single tilt `xy`; nothing stores a z.

use nalgebra::{SMatrix, SVector};

use crate::error::{Error, Result};

/// A D-vector of `f64`.
pub type Vector<const D: usize> = SVector<f64, D>;
/// A D×D matrix of `f64`.
pub type Matrix<const D: usize> = SMatrix<f64, D, D>;

/// Periodic triclinic cell: origin, upper-triangular `H` and the inverses needed to use it.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell<const D: usize> {
    lo: Vector<D>,
    h: Matrix<D>,
    h_inv: Matrix<D>,
    /// Size-reduced basis of the same lattice (|tilts| ≤ half the length they lean on).
    red: Matrix<D>,
    red_inv: Matrix<D>,
}

/// The names LAMMPS gives the tilt factors, by (row, column) of `H`.
pub fn tilt_name(row: usize, col: usize) -> &'static str {
    match (row, col) {
        (0, 1) => "xy",
        (0, 2) => "xz",
        (1, 2) => "yz",
        _ => "?",
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// A cell as LAMMPS files write it, always in three dimensions: the origin `lo`,
/// `hi = lo + (lx, ly, lz)` and the tilts `xy xz yz`. A 2d cell is the slab `zlo zhi = −0.5 0.5`
/// with zero z tilts, as LAMMPS requires for `dimension 2`. Data files and dumps convert their
/// boxes through this one type ([`Cell::from_lammps`], [`Cell::to_lammps`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LammpsBounds {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// `xy xz yz`.
    pub tilt: [f64; 3],
}

impl LammpsBounds {
    /// `lx ly lz`.
    pub fn lengths(&self) -> [f64; 3] {
        std::array::from_fn(|a| self.hi[a] - self.lo[a])
    }
}

impl<const D: usize> Cell<D> {
    /// A cell from its origin and upper-triangular `H`. Fails when `H` is not upper triangular,
    /// has a non-positive or non-finite diagonal, or any entry is not finite.
    pub fn from_h(lo: Vector<D>, h: Matrix<D>) -> Result<Self> {
        assert!(D == 2 || D == 3, "powerjam supports 2d and 3d cells only");
        if lo.iter().any(|v| !v.is_finite()) {
            return Err(Error::Geometry(format!(
                "cell origin {:?} is not finite",
                lo.as_slice()
            )));
        }
        for i in 0..D {
            let l = h[(i, i)];
            if !(l.is_finite() && l > 0.0) {
                return Err(Error::Geometry(format!(
                    "cell length l{} = {l} is not a positive finite number (hi must exceed lo)",
                    AXES[i]
                )));
            }
            for j in 0..D {
                let v = h[(i, j)];
                if j < i && v != 0.0 {
                    return Err(Error::Geometry(format!(
                        "cell matrix is not upper triangular (H[{i}][{j}] = {v}); LAMMPS cells are"
                    )));
                }
                if j > i && !v.is_finite() {
                    return Err(Error::Geometry(format!(
                        "tilt {} = {v} is not finite",
                        tilt_name(i, j)
                    )));
                }
            }
        }
        let h_inv = upper_inverse(&h);
        let red = size_reduce(&h);
        let red_inv = upper_inverse(&red);
        Ok(Cell {
            lo,
            h,
            h_inv,
            red,
            red_inv,
        })
    }

    /// A cell from origin, lengths and tilts. `tilts` is `[xy]` in 2d and `[xy, xz, yz]` in 3d.
    pub fn new(lo: Vector<D>, lengths: Vector<D>, tilts: &[f64]) -> Result<Self> {
        let expected = D * (D - 1) / 2;
        if tilts.len() != expected {
            return Err(Error::Geometry(format!(
                "a {D}d cell has {expected} tilt factors, got {}",
                tilts.len()
            )));
        }
        let mut h = Matrix::<D>::from_diagonal(&lengths);
        for (k, (i, j)) in tilt_slots::<D>().enumerate() {
            h[(i, j)] = tilts[k];
        }
        Self::from_h(lo, h)
    }

    /// An orthogonal box `[0, l]ᵈ`.
    pub fn cube(l: f64) -> Result<Self> {
        Self::new(
            Vector::<D>::zeros(),
            Vector::<D>::repeat(l),
            &[0.0; 3][..D * (D - 1) / 2],
        )
    }

    /// Origin (LAMMPS `xlo ylo zlo`).
    pub fn lo(&self) -> &Vector<D> {
        &self.lo
    }
    /// The cell matrix `H` (columns are the cell vectors).
    pub fn h(&self) -> &Matrix<D> {
        &self.h
    }
    /// `H⁻¹`, cached.
    pub fn h_inv(&self) -> &Matrix<D> {
        &self.h_inv
    }
    /// The diagonal `lx, ly[, lz]`.
    pub fn lengths(&self) -> Vector<D> {
        self.h.diagonal()
    }
    /// Upper corner of the untilted box: `lo + (lx, ly, lz)` (LAMMPS `xhi yhi zhi`).
    pub fn hi(&self) -> Vector<D> {
        self.lo + self.lengths()
    }
    /// Tilt factors in LAMMPS order: `[xy]` in 2d, `[xy, xz, yz]` in 3d.
    pub fn tilts(&self) -> Vec<f64> {
        tilt_slots::<D>().map(|(i, j)| self.h[(i, j)]).collect()
    }
    /// Tilt at `H[row][col]` (`row < col`).
    pub fn tilt(&self, row: usize, col: usize) -> f64 {
        self.h[(row, col)]
    }
    /// True when every tilt is exactly zero.
    pub fn is_orthogonal(&self) -> bool {
        tilt_slots::<D>().all(|(i, j)| self.h[(i, j)] == 0.0)
    }
    /// Volume (area in 2d): the product of the lengths.
    pub fn volume(&self) -> f64 {
        self.lengths().iter().product()
    }

    /// Reduced coordinates `s = H⁻¹ (r − lo)`.
    pub fn to_reduced(&self, r: &Vector<D>) -> Vector<D> {
        self.h_inv * (r - self.lo)
    }
    /// Cartesian coordinates `r = lo + H s`.
    pub fn to_cartesian(&self, s: &Vector<D>) -> Vector<D> {
        self.lo + self.h * s
    }

    /// Wraps `r` into the cell; returns the wrapped point and the image it came from, so that
    /// `r = wrapped + H · image` (LAMMPS image flags).
    pub fn wrap(&self, r: &Vector<D>) -> (Vector<D>, [i32; D]) {
        let s = self.to_reduced(r);
        let mut image = [0i32; D];
        let mut n = Vector::<D>::zeros();
        for a in 0..D {
            let mut k = s[a].floor();
            // frac(-1e-17) rounds to 1.0: keep s in [0, 1)
            if s[a] - k >= 1.0 {
                k += 1.0;
            }
            n[a] = k;
            image[a] = k as i32;
        }
        // subtract whole cell vectors so a point already inside comes back bit for bit
        if image.iter().all(|&k| k == 0) {
            return (*r, image);
        }
        (r - self.h * n, image)
    }

    /// Reduced coordinates folded into `[0, 1)`.
    pub fn wrapped_reduced(&self, r: &Vector<D>) -> Vector<D> {
        let mut s = self.to_reduced(r);
        for a in 0..D {
            s[a] -= s[a].floor();
            if s[a] >= 1.0 {
                s[a] = 0.0;
            }
        }
        s
    }

    /// Undoes [`Cell::wrap`]: `r + H · image`.
    pub fn unwrap(&self, r: &Vector<D>, image: &[i32; D]) -> Vector<D> {
        let n = Vector::<D>::from_fn(|a, _| image[a] as f64);
        r + self.h * n
    }

    /// Minimum-image separation vector. Exact whenever the true nearest image is closer than
    /// [`Cell::min_image_radius`]; beyond it, some image within the cell's reach is returned.
    pub fn minimum_image(&self, dr: &Vector<D>) -> Vector<D> {
        let mut ds = self.red_inv * dr;
        for a in 0..D {
            ds[a] -= ds[a].round();
        }
        self.red * ds
    }

    /// Minimum image of a separation given in reduced coordinates of the user's basis.
    pub fn minimum_image_reduced(&self, ds: &Vector<D>) -> Vector<D> {
        self.minimum_image(&(self.h * ds))
    }

    /// Distances between opposite faces of the cell: `wₐ = 1 / |row a of H⁻¹|`.
    pub fn perpendicular_widths(&self) -> Vector<D> {
        widths(&self.h_inv)
    }

    /// Perpendicular widths of the size-reduced basis (at least those of the user's basis).
    pub fn reduced_perpendicular_widths(&self) -> Vector<D> {
        widths(&self.red_inv)
    }

    /// Half the smallest perpendicular width of the size-reduced cell: the largest separation
    /// for which [`Cell::minimum_image`] is guaranteed to be the nearest image.
    pub fn min_image_radius(&self) -> f64 {
        0.5 * self.reduced_perpendicular_widths().min()
    }

    /// The size-reduced basis of the same lattice, with the same origin.
    pub fn size_reduced(&self) -> Cell<D> {
        Cell {
            lo: self.lo,
            h: self.red,
            h_inv: self.red_inv,
            red: self.red,
            red_inv: self.red_inv,
        }
    }

    /// True when every tilt is within half of the length it leans on (LAMMPS's default limit).
    pub fn tilts_within_half(&self) -> bool {
        tilt_slots::<D>().all(|(i, j)| self.h[(i, j)].abs() <= 0.5 * self.h[(i, i)] * (1.0 + 1e-12))
    }

    /// Reciprocal basis `2π H⁻ᵀ`: column `a` is the reciprocal vector `q_a`, so `q = B n`.
    pub fn reciprocal(&self) -> Matrix<D> {
        self.h_inv.transpose() * (2.0 * std::f64::consts::PI)
    }

    /// The wave vector of integer triple `n`: `q = 2π H⁻ᵀ n`.
    pub fn wave_vector(&self, n: &[i64; D]) -> Vector<D> {
        let nv = Vector::<D>::from_fn(|a, _| n[a] as f64);
        self.reciprocal() * nv
    }

    /// The `D`-dimensional cell of LAMMPS bounds: 2d takes `x, y` and the tilt `xy`, and refuses
    /// z tilts (a 2d box has none).
    pub fn from_lammps(b: &LammpsBounds) -> Result<Self> {
        let len = b.lengths();
        let tilts: &[f64] = if D == 2 {
            if b.tilt[1] != 0.0 || b.tilt[2] != 0.0 {
                return Err(Error::Geometry(format!(
                    "a 2d box cannot have xz or yz tilts (xz = {}, yz = {})",
                    b.tilt[1], b.tilt[2]
                )));
            }
            &b.tilt[..1]
        } else {
            &b.tilt
        };
        Self::new(
            Vector::<D>::from_fn(|a, _| b.lo[a]),
            Vector::<D>::from_fn(|a, _| len[a]),
            tilts,
        )
    }

    /// The bounds LAMMPS writes for this cell (2d: z from −0.5 to 0.5, zero z tilts).
    pub fn to_lammps(&self) -> LammpsBounds {
        let hi = self.hi();
        let tilt = |i: usize, j: usize| if j < D { self.tilt(i, j) } else { 0.0 };
        LammpsBounds {
            lo: std::array::from_fn(|a| if a < D { self.lo[a] } else { -0.5 }),
            hi: std::array::from_fn(|a| if a < D { hi[a] } else { 0.5 }),
            tilt: [tilt(0, 1), tilt(0, 2), tilt(1, 2)],
        }
    }

    /// Same cell with a new matrix, same origin.
    pub fn with_h(&self, h: Matrix<D>) -> Result<Self> {
        Self::from_h(self.lo, h)
    }
}

/// Positions `(row, col)` of the tilt factors in `H`, in LAMMPS order (xy, xz, yz).
pub fn tilt_slots<const D: usize>() -> impl Iterator<Item = (usize, usize)> {
    [(0usize, 1usize), (0, 2), (1, 2)]
        .into_iter()
        .filter(|&(_, j)| j < D)
}

fn widths<const D: usize>(inv: &Matrix<D>) -> Vector<D> {
    Vector::<D>::from_fn(|a, _| 1.0 / inv.row(a).norm())
}

/// Inverse of an upper-triangular matrix by back substitution: exact structure, no pivoting,
/// and the zeros below the diagonal stay exactly zero.
fn upper_inverse<const D: usize>(h: &Matrix<D>) -> Matrix<D> {
    let mut inv = Matrix::<D>::zeros();
    for i in (0..D).rev() {
        inv[(i, i)] = 1.0 / h[(i, i)];
        for j in i + 1..D {
            let mut acc = 0.0;
            for k in i + 1..=j {
                acc += h[(i, k)] * inv[(k, j)];
            }
            inv[(i, j)] = -acc / h[(i, i)];
        }
    }
    inv
}

/// Size reduction of the basis (LAMMPS's box flip applied until no tilt exceeds half its
/// length): column j loses integer multiples of columns i < j, lowest row first, so that each
/// subtraction leaves the rows already reduced untouched.
fn size_reduce<const D: usize>(h: &Matrix<D>) -> Matrix<D> {
    let mut r = *h;
    for j in 1..D {
        for i in (0..j).rev() {
            let k = (r[(i, j)] / r[(i, i)]).round();
            if k != 0.0 {
                for row in 0..=i {
                    r[(row, j)] -= k * r[(row, i)];
                }
            }
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};
    use rand::{Rng, SeedableRng};

    fn tilted3(xy: f64, xz: f64, yz: f64) -> Cell<3> {
        Cell::new(
            Vector3::new(-1.5, 0.25, 3.0),
            Vector3::new(10.0, 8.0, 6.0),
            &[xy, xz, yz],
        )
        .unwrap()
    }

    /// Brute-force nearest image over a generous range of lattice translations.
    fn brute_min_image<const D: usize>(c: &Cell<D>, dr: &Vector<D>) -> Vector<D> {
        let mut best = *dr;
        let range = -4i64..=4;
        let mut idx = [0i64; D];
        let total = 9usize.pow(D as u32);
        for k in 0..total {
            let mut m = k;
            for a in 0..D {
                idx[a] = (m % 9) as i64 - 4;
                m /= 9;
            }
            debug_assert!(idx.iter().all(|v| range.contains(v)));
            let n = Vector::<D>::from_fn(|a, _| idx[a] as f64);
            let cand = dr + c.h() * n;
            if cand.norm() < best.norm() {
                best = cand;
            }
        }
        best
    }

    #[test]
    fn inverse_is_exact_inverse() {
        let c = tilted3(4.9, -3.0, 2.5);
        let id = c.h() * c.h_inv();
        assert!((id - Matrix::<3>::identity()).norm() < 1e-15);
        assert_eq!(c.h_inv()[(1, 0)], 0.0);
        assert_eq!(c.h_inv()[(2, 1)], 0.0);
    }

    #[test]
    fn volume_and_tilts_in_lammps_order() {
        let c = tilted3(1.0, 2.0, 3.0);
        assert_eq!(c.volume(), 480.0);
        assert_eq!(c.tilts(), vec![1.0, 2.0, 3.0]);
        assert_eq!(c.hi(), Vector3::new(8.5, 8.25, 9.0));
        let c2 = Cell::<2>::new(Vector2::zeros(), Vector2::new(3.0, 2.0), &[0.5]).unwrap();
        assert_eq!(c2.tilts(), vec![0.5]);
        assert_eq!(c2.volume(), 6.0);
    }

    #[test]
    fn reduced_cartesian_round_trip_with_half_box_tilts() {
        let c = tilted3(5.0, -5.0, 4.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..1000 {
            let r = Vector3::new(
                rng.random_range(-30.0..30.0),
                rng.random_range(-30.0..30.0),
                rng.random_range(-30.0..30.0),
            );
            let back = c.to_cartesian(&c.to_reduced(&r));
            assert!((back - r).norm() < 1e-12);
        }
    }

    #[test]
    fn reciprocal_matches_paper_components() {
        // The appendix gives q for each component explicitly.
        let (lx, ly, lz, xy, xz, yz) = (10.0, 8.0, 6.0, 4.9, -3.0, 2.5);
        let c = tilted3(xy, xz, yz);
        let n = [2i64, -3, 5];
        let q = c.wave_vector(&n);
        let tau = 2.0 * std::f64::consts::PI;
        let (nx, ny, nz) = (2.0, -3.0, 5.0);
        let qx = tau * nx / lx;
        let qy = tau * (ny / ly - nx * xy / (lx * ly));
        let qz = tau * (nz / lz - ny * yz / (ly * lz) + nx * (yz * xy - ly * xz) / (lx * ly * lz));
        assert!((q - Vector3::new(qx, qy, qz)).norm() < 1e-13);
        // q · H s = 2π n · s
        let s = Vector3::new(0.3, 0.7, 0.1);
        let dot = q.dot(&(c.h() * s));
        assert!((dot - tau * (nx * 0.3 + ny * 0.7 + nz * 0.1)).abs() < 1e-12);
    }

    #[test]
    fn wrap_returns_point_inside_and_image_that_restores_it() {
        let c = tilted3(5.0, 2.0, -4.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        for _ in 0..1000 {
            let r = Vector3::new(
                rng.random_range(-50.0..50.0),
                rng.random_range(-50.0..50.0),
                rng.random_range(-50.0..50.0),
            );
            let (w, img) = c.wrap(&r);
            let s = c.to_reduced(&w);
            assert!(s.iter().all(|v| (-1e-12..1.0).contains(v)), "{s:?}");
            assert!((c.unwrap(&w, &img) - r).norm() < 1e-11);
        }
        // a point a hair below the origin wraps to the top, never to s = 1
        let (w, img) = c.wrap(&(c.lo() - Vector3::new(0.0, 0.0, 1e-17)));
        let s = c.to_reduced(&w);
        assert!(s[2] < 1.0);
        assert!(img[2] == -1 || img[2] == 0);
    }

    #[test]
    fn minimum_image_is_nearest_within_radius_even_for_large_tilts() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for &(xy, xz, yz) in &[
            (0.0, 0.0, 0.0),
            (5.0, -5.0, 4.0),
            (9.0, 13.0, -7.5),
            (-17.0, 3.0, 11.0),
        ] {
            let c = tilted3(xy, xz, yz);
            let rmax = c.min_image_radius();
            assert!(rmax > 0.0);
            for _ in 0..2000 {
                let dr = Vector3::new(
                    rng.random_range(-40.0..40.0),
                    rng.random_range(-40.0..40.0),
                    rng.random_range(-40.0..40.0),
                );
                let mi = c.minimum_image(&dr);
                let bf = brute_min_image(&c, &dr);
                // same lattice class
                let diff = c.h_inv() * (mi - dr);
                assert!(diff.iter().all(|v| (v - v.round()).abs() < 1e-9));
                if bf.norm() < rmax {
                    assert!(
                        (mi - bf).norm() < 1e-10,
                        "tilts {xy} {xz} {yz}: {mi:?} vs {bf:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn minimum_image_2d_tilted() {
        let c = Cell::<2>::new(Vector2::new(1.0, -2.0), Vector2::new(7.0, 5.0), &[3.4]).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for _ in 0..2000 {
            let dr = Vector2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0));
            let bf = brute_min_image(&c, &dr);
            if bf.norm() < c.min_image_radius() {
                assert!((c.minimum_image(&dr) - bf).norm() < 1e-10);
            }
        }
    }

    #[test]
    fn size_reduction_keeps_lattice_and_bounds_tilts() {
        let c = tilted3(23.0, -17.0, 13.0);
        let r = c.size_reduced();
        assert!(r.tilts_within_half());
        assert!(!c.tilts_within_half());
        assert!((r.volume() - c.volume()).abs() < 1e-9);
        // each reduced basis vector is an integer combination of the original ones
        let m = c.h_inv() * r.h();
        assert!(m.iter().all(|v| (v - v.round()).abs() < 1e-12));
        let widths = r.perpendicular_widths();
        assert!(widths
            .iter()
            .zip(c.perpendicular_widths().iter())
            .all(|(a, b)| a >= &(b - 1e-12)));
    }

    #[test]
    fn perpendicular_widths_of_sheared_square() {
        // 2d: width across y is ly; across x it is lx·ly / sqrt(ly² + xy²)
        let c = Cell::<2>::new(Vector2::zeros(), Vector2::new(4.0, 3.0), &[2.0]).unwrap();
        let w = c.perpendicular_widths();
        assert!((w[1] - 3.0).abs() < 1e-14);
        assert!((w[0] - 12.0 / (9.0f64 + 4.0).sqrt()).abs() < 1e-14);
    }

    #[test]
    fn not_a_box_is_rejected() {
        assert!(Cell::<3>::new(Vector3::zeros(), Vector3::new(1.0, 0.0, 1.0), &[0.0; 3]).is_err());
        assert!(Cell::<3>::new(Vector3::zeros(), Vector3::new(1.0, -1.0, 1.0), &[0.0; 3]).is_err());
        assert!(Cell::<3>::new(
            Vector3::zeros(),
            Vector3::new(1.0, 1.0, 1.0),
            &[f64::NAN, 0.0, 0.0]
        )
        .is_err());
        assert!(
            Cell::<2>::new(Vector2::zeros(), Vector2::new(f64::INFINITY, 1.0), &[0.0]).is_err()
        );
        assert!(Cell::<2>::new(Vector2::zeros(), Vector2::new(1.0, 1.0), &[0.0, 0.0]).is_err());
        let mut h = Matrix::<3>::identity();
        h[(2, 0)] = 0.1;
        assert!(Cell::<3>::from_h(Vector3::zeros(), h).is_err());
    }

    #[test]
    fn lammps_bounds_round_trip_and_2d_refuses_z_tilts() {
        let c3 = Cell::<3>::new(
            Vector::<3>::new(-1.0, 0.5, 2.0),
            Vector::<3>::new(4.0, 3.0, 5.0),
            &[0.7, -0.4, 0.3],
        )
        .unwrap();
        let b = c3.to_lammps();
        assert_eq!(b.tilt, [0.7, -0.4, 0.3]);
        assert_eq!(Cell::<3>::from_lammps(&b).unwrap(), c3);
        let c2 = Cell::<2>::new(
            Vector::<2>::new(1.0, -2.0),
            Vector::<2>::new(6.0, 7.0),
            &[1.5],
        )
        .unwrap();
        let b2 = c2.to_lammps();
        assert_eq!((b2.lo[2], b2.hi[2], b2.tilt), (-0.5, 0.5, [1.5, 0.0, 0.0]));
        assert_eq!(Cell::<2>::from_lammps(&b2).unwrap(), c2);
        let e = Cell::<2>::from_lammps(&b).unwrap_err().to_string();
        assert!(e.contains("a 2d box cannot have xz or yz tilts"), "{e}");
    }
}
