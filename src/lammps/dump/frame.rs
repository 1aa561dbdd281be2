//! One dump frame with every column, and its conversion to a [`Packing`].

use std::path::PathBuf;

use serde::Serialize;

use super::bounds::DumpBox;
use crate::error::{Error, Result};
use crate::lammps::atoms::{self, Atoms3};
use crate::packing::{AnyPacking, Packing};

/// Per-atom columns a packing does not model, by name, in the packing's particle order.
pub type ExtraColumns = Vec<(String, Vec<f64>)>;

/// The values of one per-atom column.
#[derive(Clone, Debug, PartialEq)]
pub enum ColumnData {
    /// Integer columns (`id`, `type`, `mol`, `proc`, `ix iy iz`).
    Int(Vec<i64>),
    /// Everything numeric that is not an integer by name.
    Float(Vec<f64>),
    /// Text columns (`element`, type labels), kept as written.
    Str(Vec<String>),
}

impl ColumnData {
    pub fn len(&self) -> usize {
        match self {
            ColumnData::Int(v) => v.len(),
            ColumnData::Float(v) => v.len(),
            ColumnData::Str(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// `int`, `float` or `string`.
    pub fn kind(&self) -> &'static str {
        match self {
            ColumnData::Int(_) => "int",
            ColumnData::Float(_) => "float",
            ColumnData::Str(_) => "string",
        }
    }
    /// The values as floats (`None` for text).
    pub fn to_f64(&self) -> Option<Vec<f64>> {
        match self {
            ColumnData::Int(v) => Some(v.iter().map(|&x| x as f64).collect()),
            ColumnData::Float(v) => Some(v.clone()),
            ColumnData::Str(_) => None,
        }
    }
    /// Bytes held by the values (strings: their text).
    pub fn bytes(&self) -> usize {
        match self {
            ColumnData::Int(v) => v.len() * 8,
            ColumnData::Float(v) => v.len() * 8,
            ColumnData::Str(v) => v.iter().map(|s| s.len() + 24).sum(),
        }
    }
    fn permute(&mut self, order: &[usize]) {
        fn p<T: Clone>(v: &mut Vec<T>, order: &[usize]) {
            *v = order.iter().map(|&i| v[i].clone()).collect();
        }
        match self {
            ColumnData::Int(v) => p(v, order),
            ColumnData::Float(v) => p(v, order),
            ColumnData::Str(v) => p(v, order),
        }
    }
}

/// A named column.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    pub name: String,
    pub data: ColumnData,
}

/// Where a run of a frame's rows came from (a frame of a per-processor set has one span per
/// processor file).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Span {
    pub path: PathBuf,
    /// Line of the first atom row.
    pub first_line: u64,
    pub rows: usize,
}

/// One snapshot: header, box and all columns, in file order, with vector columns of a
/// general-triclinic dump already rotated onto the restricted cell (see [`DumpBox`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// 0-based index in the dump (or series).
    pub index: usize,
    /// `ITEM: UNITS` (written once, in the first frame; carried forward).
    pub units: Option<String>,
    /// `ITEM: TIME`.
    pub time: Option<f64>,
    pub timestep: u64,
    pub bbox: DumpBox,
    pub columns: Vec<Column>,
    /// Row origins, for error messages.
    pub spans: Vec<Span>,
    /// Line of the `ITEM: ATOMS` header (first part).
    pub atoms_line: u64,
}

/// Header of a frame without its atoms (what skipping a frame learns).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameInfo {
    pub index: usize,
    pub units: Option<String>,
    pub time: Option<f64>,
    pub timestep: u64,
    pub natoms: u64,
    pub bbox: DumpBox,
    pub columns: Vec<String>,
    pub path: PathBuf,
    pub atoms_line: u64,
}

/// Names that hold integers.
pub(crate) fn int_by_name(name: &str) -> bool {
    matches!(
        name,
        "id" | "type" | "mol" | "proc" | "procp1" | "ix" | "iy" | "iz"
    )
}

/// Names that must hold numbers even when the first row says otherwise.
pub(crate) fn numeric_by_name(name: &str) -> bool {
    matches!(name, "id" | "ix" | "iy" | "iz")
        || coordinate_sets().iter().any(|s| s.contains(&name))
        || matches!(name, "radius" | "diameter" | "mass")
}

/// Names that are text.
pub(crate) fn text_by_name(name: &str) -> bool {
    matches!(name, "element" | "typelabel")
}

/// The coordinate sets, in the order a packing prefers them.
pub(crate) fn coordinate_sets() -> [[&'static str; 3]; 4] {
    [
        ["x", "y", "z"],
        ["xs", "ys", "zs"],
        ["xu", "yu", "zu"],
        ["xsu", "ysu", "zsu"],
    ]
}

/// Vector triplets LAMMPS rotates for `dump_modify triclinic/general yes`.
pub(crate) const VECTOR_TRIPLETS: [[&str; 3]; 6] = [
    ["vx", "vy", "vz"],
    ["fx", "fy", "fz"],
    ["mux", "muy", "muz"],
    ["omegax", "omegay", "omegaz"],
    ["angmomx", "angmomy", "angmomz"],
    ["tqx", "tqy", "tqz"],
];

/// Which coordinates a frame's positions came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CoordinateSource {
    /// `x y z` as written.
    Real,
    /// `xs ys zs` through `lo + H s`.
    Scaled,
    /// `xu yu zu`: unwrapped.
    Unwrapped,
    /// `xsu ysu zsu` through `lo + H s`: unwrapped.
    ScaledUnwrapped,
}

/// Cartesian positions (restricted cell frame) and image flags of a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Coordinates {
    pub source: CoordinateSource,
    pub positions: Vec<[f64; 3]>,
    /// `ix iy iz` from the file, or derived from `xu − x` when both are present.
    pub images: Option<Vec<[i32; 3]>>,
    /// False when the frame has no z coordinate column at all.
    pub has_z: bool,
}

/// One dump frame as a packing, with the per-atom columns the packing does not model
/// (rattler flags, contact counts, forces, ...) in the packing's particle order.
pub struct FramePacking {
    pub packing: AnyPacking,
    pub timestep: u64,
    pub extra: ExtraColumns,
}

impl Frame {
    /// Number of atoms.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, |c| c.data.len())
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Column names in file order.
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|c| c.name.as_str()).collect()
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&ColumnData> {
        self.columns
            .iter()
            .find(|c| c.name == name)
            .map(|c| &c.data)
    }

    /// A float column as a slice (`None` when absent or not a float column).
    pub fn float(&self, name: &str) -> Option<&[f64]> {
        match self.column(name)? {
            ColumnData::Float(v) => Some(v),
            _ => None,
        }
    }

    /// An integer column as a slice.
    pub fn int(&self, name: &str) -> Option<&[i64]> {
        match self.column(name)? {
            ColumnData::Int(v) => Some(v),
            _ => None,
        }
    }

    /// A numeric column as floats (integers converted).
    pub fn f64s(&self, name: &str) -> Option<Vec<f64>> {
        self.column(name)?.to_f64()
    }

    /// Atom ids (`id` column).
    pub fn ids(&self) -> Option<&[i64]> {
        self.int("id")
    }

    /// Bytes held by all columns: the "arrays of one frame".
    pub fn bytes(&self) -> usize {
        self.columns.iter().map(|c| c.data.bytes()).sum()
    }

    /// File and line of row `row`.
    pub fn line_of(&self, row: usize) -> (PathBuf, u64) {
        let mut r = row;
        for s in &self.spans {
            if r < s.rows {
                return (s.path.clone(), s.first_line + r as u64);
            }
            r -= s.rows;
        }
        let p = self
            .spans
            .first()
            .map(|s| s.path.clone())
            .unwrap_or_default();
        (p, self.atoms_line)
    }

    fn err_at(&self, row: usize, msg: impl Into<String>) -> Error {
        let (p, l) = self.line_of(row);
        Error::parse(p, l, msg)
    }

    fn err_header(&self, msg: impl Into<String>) -> Error {
        let p = self
            .spans
            .first()
            .map(|s| s.path.clone())
            .unwrap_or_default();
        Error::parse(p, self.atoms_line, msg)
    }

    /// Reorders rows by atom id (file order is kept otherwise). Spans no longer apply, so
    /// errors after sorting name the `ITEM: ATOMS` line.
    pub fn sort_by_id(&mut self) {
        let Some(ids) = self.ids() else { return };
        let mut order: Vec<usize> = (0..ids.len()).collect();
        order.sort_by_key(|&i| ids[i]);
        if order.windows(2).all(|w| w[0] < w[1]) {
            return;
        }
        for c in &mut self.columns {
            c.data.permute(&order);
        }
        let path = self
            .spans
            .first()
            .map(|s| s.path.clone())
            .unwrap_or_default();
        self.spans = vec![Span {
            path,
            first_line: self.atoms_line,
            rows: 0,
        }];
    }

    /// Cartesian positions in the restricted cell, from the best coordinates present (real
    /// before scaled, wrapped-with-images before unwrapped), with image flags.
    pub fn coordinates(&self) -> Result<Coordinates> {
        let n = self.len();
        let sets = coordinate_sets();
        let has = |s: &[&str; 3]| s[..2].iter().all(|c| self.column(c).is_some());
        let Some(k) = (0..4).find(|&k| has(&sets[k])) else {
            return Err(self.err_header(format!(
                "no coordinates: expected columns x y z, xs ys zs, xu yu zu or xsu ysu zsu, found {}",
                self.names().join(" ")
            )));
        };
        let set = sets[k];
        let has_z = self.column(set[2]).is_some();
        let get = |name: &str| -> Result<Vec<f64>> {
            match self.column(name) {
                None => Ok(vec![0.0; n]),
                Some(c) => c.to_f64().ok_or_else(|| {
                    self.err_header(format!("column {name} holds text, expected numbers"))
                }),
            }
        };
        let (cx, cy) = (get(set[0])?, get(set[1])?);
        // a 2d scaled frame without zs sits on z = 0: s_z = −zlo / lz
        let cz = if has_z {
            get(set[2])?
        } else if k % 2 == 1 {
            let lz = self.bbox.lengths()[2];
            vec![if lz > 0.0 { -self.bbox.lo[2] / lz } else { 0.0 }; n]
        } else {
            vec![0.0; n]
        };
        let scaled = k % 2 == 1;
        let mut positions: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let v = [cx[i], cy[i], cz[i]];
                if scaled {
                    self.bbox.scaled_to_cartesian(v)
                } else {
                    v
                }
            })
            .collect();
        if !has_z {
            for p in &mut positions {
                p[2] = 0.0;
            }
        }
        let source = [
            CoordinateSource::Real,
            CoordinateSource::Scaled,
            CoordinateSource::Unwrapped,
            CoordinateSource::ScaledUnwrapped,
        ][k];
        let mut images = None;
        if k < 2 {
            if let (Some(ix), Some(iy)) = (self.column("ix"), self.column("iy")) {
                let iz = self.column("iz");
                let (ColumnData::Int(ix), ColumnData::Int(iy)) = (ix, iy) else {
                    return Err(self.err_header("image flags ix iy must be integers"));
                };
                let iz: Option<&Vec<i64>> = match iz {
                    Some(ColumnData::Int(v)) => Some(v),
                    None => None,
                    Some(_) => return Err(self.err_header("image flag iz must be an integer")),
                };
                let mut im = Vec::with_capacity(n);
                for i in 0..n {
                    let f = [ix[i], iy[i], iz.map_or(0, |v| v[i])];
                    let mut o = [0i32; 3];
                    for a in 0..3 {
                        o[a] = i32::try_from(f[a]).map_err(|_| {
                            self.err_at(
                                i,
                                format!("image flag {} is outside the 32-bit range", f[a]),
                            )
                        })?;
                    }
                    im.push(o);
                }
                images = Some(im);
            } else if let Some(ku) = [k + 2].into_iter().find(|&ku| has(&sets[ku])) {
                // unwrapped coordinates beside wrapped ones give the images: n = H⁻¹ (xu − x)
                let u = Frame::coordinates_of(self, ku)?;
                let h = self.bbox.h();
                let hinv = h.try_inverse().unwrap_or(h);
                let mut im = Vec::with_capacity(n);
                for i in 0..n {
                    let d = nalgebra::Vector3::new(
                        u[i][0] - positions[i][0],
                        u[i][1] - positions[i][1],
                        u[i][2] - positions[i][2],
                    );
                    let s = hinv * d;
                    let mut o = [0i32; 3];
                    for a in 0..3 {
                        let r = s[a].round();
                        if !(r.abs() < 2e9) || (s[a] - r).abs() > 1e-3 {
                            return Err(self.err_at(
                                i,
                                format!(
                                    "{} − {} is not a whole number of cell vectors; the unwrapped \
                                     and wrapped coordinates disagree",
                                    sets[ku][a], set[a]
                                ),
                            ));
                        }
                        o[a] = r as i32;
                    }
                    im.push(o);
                }
                images = Some(im);
            }
        }
        Ok(Coordinates {
            source,
            positions,
            images,
            has_z,
        })
    }

    fn coordinates_of(&self, k: usize) -> Result<Vec<[f64; 3]>> {
        let set = coordinate_sets()[k];
        let n = self.len();
        let get = |name: &str| self.column(name).and_then(|c| c.to_f64());
        let (x, y) = (
            get(set[0]).unwrap_or_default(),
            get(set[1]).unwrap_or_default(),
        );
        let z = get(set[2]).unwrap_or_else(|| vec![0.0; n]);
        Ok((0..n)
            .map(|i| {
                let v = [x[i], y[i], z[i]];
                if k % 2 == 1 {
                    self.bbox.scaled_to_cartesian(v)
                } else {
                    v
                }
            })
            .collect())
    }

    /// The dimension this frame describes, by the rule shared with data files
    /// ([`atoms::detect_dimension`]): 2 when it has no z coordinates, a zero z extent, or no z
    /// tilts and every z = 0 (an empty frame: z bounds ±0.5, LAMMPS's 2d default).
    pub fn detect_dimension(&self) -> usize {
        let b = self.bbox.bounds();
        // the box alone decides before any coordinate is converted
        if b.hi[2] == b.lo[2] {
            return 2;
        }
        if b.tilt[1] != 0.0 || b.tilt[2] != 0.0 {
            return 3;
        }
        match self.coordinates() {
            Ok(c) => atoms::detect_dimension(
                &b,
                &Atoms3 {
                    positions: c.positions,
                    has_z: c.has_z,
                    ..Atoms3::default()
                },
            ),
            Err(_) => 3,
        }
    }

    /// The frame as a packing of dimension `dim` (or detected): ids, types, diameters (from
    /// `diameter` or `2 × radius`), densities (`density`, or `mass` over the sphere volume,
    /// else 1), positions, images, velocities (`vx vy vz`), and every other numeric column
    /// in `extra`, named as in the file.
    pub fn to_packing(&self, dim: Option<usize>) -> Result<FramePacking> {
        let dim = atoms::choose_dimension(dim, || self.detect_dimension())?;
        let (packing, extra) = if dim == 2 {
            let (p, e) = self.packing_dim::<2>()?;
            (AnyPacking::Two(p), e)
        } else {
            let (p, e) = self.packing_dim::<3>()?;
            (AnyPacking::Three(p), e)
        };
        Ok(FramePacking {
            packing,
            timestep: self.timestep,
            extra,
        })
    }

    /// [`Frame::to_packing`] for a known dimension: the frame's atoms in three dimensions
    /// ([`Frame::atoms3`]), converted as a data file's are ([`atoms::into_packing`]).
    pub fn packing_dim<const D: usize>(&self) -> Result<(Packing<D>, ExtraColumns)> {
        let (atoms3, used) = self.atoms3()?;
        let packing =
            atoms::into_packing::<D>(&self.bbox.bounds(), atoms3).map_err(|e| match e.row {
                Some(i) => self.err_at(i, e.message),
                None => self.err_header(e.message),
            })?;
        let extra = self
            .columns
            .iter()
            .filter(|c| !used.contains(&c.name.as_str()))
            .filter_map(|c| c.data.to_f64().map(|v| (c.name.clone(), v)))
            .collect();
        Ok((packing, extra))
    }

    /// The per-atom data a packing models, in three dimensions, and the names of the columns
    /// it used (the others become extra columns).
    pub fn atoms3(&self) -> Result<(Atoms3, Vec<&'static str>)> {
        let coords = self.coordinates()?;
        let mut used: Vec<&'static str> = coordinate_sets().into_iter().flatten().collect();
        used.extend(["ix", "iy", "iz", "id", "type"]);
        let ids = self.atom_ids()?;
        let types = self.atom_types()?;
        let (diameters, size_column) = self.diameters()?;
        used.push(size_column);
        let (densities, density_column) = self.densities(&diameters)?;
        used.extend(density_column);
        let velocities = self.velocities()?;
        if velocities.is_some() {
            used.extend(["vx", "vy", "vz"]);
        }
        let atoms = Atoms3 {
            ids,
            types,
            diameters,
            densities,
            positions: coords.positions,
            images: coords.images,
            velocities,
            has_z: coords.has_z,
        };
        Ok((atoms, used))
    }

    /// Ids from the `id` column, or 1..=N without one.
    fn atom_ids(&self) -> Result<Vec<u64>> {
        match self.column("id") {
            None => Ok((1..=self.len() as u64).collect()),
            Some(ColumnData::Int(v)) => v
                .iter()
                .enumerate()
                .map(|(i, &x)| {
                    u64::try_from(x).map_err(|_| self.err_at(i, format!("atom id {x} is negative")))
                })
                .collect(),
            Some(_) => Err(self.err_header("column id must hold integers")),
        }
    }

    /// Types from the `type` column (type labels numbered in order of first appearance), or 1.
    fn atom_types(&self) -> Result<Vec<u32>> {
        match self.column("type") {
            None => Ok(vec![1; self.len()]),
            Some(ColumnData::Int(v)) => v
                .iter()
                .enumerate()
                .map(|(i, &x)| {
                    u32::try_from(x).map_err(|_| {
                        self.err_at(i, format!("atom type {x} is not a positive 32-bit integer"))
                    })
                })
                .collect(),
            Some(ColumnData::Str(v)) => {
                let mut labels: Vec<&str> = Vec::new();
                Ok(v.iter()
                    .map(|s| match labels.iter().position(|l| l == s) {
                        Some(k) => k as u32 + 1,
                        None => {
                            labels.push(s);
                            labels.len() as u32
                        }
                    })
                    .collect())
            }
            Some(ColumnData::Float(_)) => {
                Err(self.err_header("column type must hold integers or labels"))
            }
        }
    }

    /// A numeric column as floats, `None` when absent; text is an error.
    fn numeric(&self, name: &str) -> Result<Option<Vec<f64>>> {
        match self.column(name) {
            None => Ok(None),
            Some(c) => c.to_f64().map(Some).ok_or_else(|| {
                self.err_header(format!("column {name} holds text, expected numbers"))
            }),
        }
    }

    /// Diameters from `diameter` or `2 × radius`, and the column they came from.
    fn diameters(&self) -> Result<(Vec<f64>, &'static str)> {
        let (d, column) = if let Some(d) = self.numeric("diameter")? {
            (d, "diameter")
        } else if let Some(r) = self.numeric("radius")? {
            (r.iter().map(|r| 2.0 * r).collect(), "radius")
        } else {
            return Err(self.err_header(format!(
                "no diameter or radius column (found {}); a packing needs particle sizes: dump \
                 them with `dump custom … diameter` (atom_style sphere)",
                self.names().join(" ")
            )));
        };
        if let Some(i) = d.iter().position(|&d| !(d > 0.0 && d.is_finite())) {
            return Err(self.err_at(
                i,
                format!(
                    "diameter {} must be positive (point particles are not spheres)",
                    d[i]
                ),
            ));
        }
        Ok((d, column))
    }

    /// Densities from `density`, or `mass` over the sphere volume, else 1; and the column used.
    fn densities(&self, diameters: &[f64]) -> Result<(Vec<f64>, Option<&'static str>)> {
        let (rho, column) = if let Some(rho) = self.numeric("density")? {
            (rho, Some("density"))
        } else if let Some(m) = self.numeric("mass")? {
            let rho = m
                .iter()
                .zip(diameters)
                .map(|(m, d)| m / crate::packing::sphere_mass(*d, 1.0))
                .collect();
            (rho, Some("mass"))
        } else {
            (vec![1.0; self.len()], None)
        };
        if let Some(i) = rho.iter().position(|&r| !(r > 0.0 && r.is_finite())) {
            return Err(self.err_at(i, format!("density {} must be positive and finite", rho[i])));
        }
        Ok((rho, column))
    }

    /// Velocities from `vx vy [vz]`, when the frame has them.
    fn velocities(&self) -> Result<Option<Vec<[f64; 3]>>> {
        let (Some(vx), Some(vy)) = (self.numeric("vx")?, self.numeric("vy")?) else {
            return Ok(None);
        };
        let vz = self.numeric("vz")?;
        Ok(Some(
            (0..self.len())
                .map(|i| [vx[i], vy[i], vz.as_ref().map_or(0.0, |z| z[i])])
                .collect(),
        ))
    }
}
