//! `import powerjam`: the library's readers and analyses on numpy arrays.
//!
//! Each function is the library call the command line makes, with the command's defaults, so
//! `powerjam.structure_factor(powerjam.read(f))` gives the bins `powerjam sq f` prints, and the
//! same holds for `rattlers` and `fit`. Nothing is recomputed in Python.
//!
//! Errors keep their place: a malformed file raises `powerjam.ParseError` (a `ValueError`)
//! whose `path` and `line` name where, I/O failures raise `OSError` with the file name, bad
//! parameters `ValueError`, and failed computations `powerjam.Error`.

use std::path::PathBuf;

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use powerjam::app::input::{InputArgs, Loaded};
use powerjam::contacts::{ContactNetwork, Rattlers};
use powerjam::fractal::{auto_fit, fit_power_law, AutoWindow, Curve};
use powerjam::packing::{AnyPacking, Packing as Pk};
use powerjam::sq::{Binning, Method, StructureFactor, Weights};

pyo3::create_exception!(
    powerjam,
    Error,
    pyo3::exceptions::PyRuntimeError,
    "A computation that powerjam refused or could not finish (the message says why)."
);
pyo3::create_exception!(
    powerjam,
    ParseError,
    PyValueError,
    "Malformed input in a file; `path` and `line` say where (`line` counts from 1)."
);

/// The library's error as the Python exception a user expects.
fn to_py(e: &powerjam::Error) -> PyErr {
    use powerjam::Error as E;
    match e {
        E::Parse { path, line, .. } => Python::attach(|py| {
            let err = ParseError::new_err(e.to_string());
            let v = err.value(py);
            // attributes on a fresh exception object cannot fail short of memory exhaustion
            let _ = v.setattr("path", path.display().to_string());
            let _ = v.setattr("line", *line);
            err
        }),
        E::Io { path, source } => os_error(source, &e.to_string(), path),
        E::Param(_) => PyValueError::new_err(e.to_string()),
        E::Geometry(_) | E::External(_) | E::Unstable(_) => Error::new_err(e.to_string()),
    }
}

fn os_error(source: &std::io::Error, msg: &str, path: &std::path::Path) -> PyErr {
    let args = (
        source.raw_os_error().unwrap_or(0),
        msg.to_string(),
        path.display().to_string(),
    );
    match source.kind() {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(args),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(args),
        _ => PyOSError::new_err(args),
    }
}

/// An `anyhow` error from the command layer: the library error inside it when there is one,
/// with the whole context chain as the message.
fn any_to_py(e: anyhow::Error) -> PyErr {
    if let Some(pe) = e.downcast_ref::<powerjam::Error>() {
        let err = to_py(pe);
        if matches!(pe, powerjam::Error::Parse { .. }) {
            return err;
        }
        let chain = format!("{e:#}");
        if chain == pe.to_string() {
            return err;
        }
        return match pe {
            powerjam::Error::Io { path, source } => os_error(source, &chain, path),
            powerjam::Error::Param(_) => PyValueError::new_err(chain),
            _ => Error::new_err(chain),
        };
    }
    if let Some(io) = e.downcast_ref::<std::io::Error>() {
        return PyOSError::new_err((io.raw_os_error().unwrap_or(0), format!("{e:#}")));
    }
    Error::new_err(format!("{e:#}"))
}

fn lib<T>(r: powerjam::Result<T>) -> PyResult<T> {
    r.map_err(|e| to_py(&e))
}

/// A packing read from a LAMMPS data file or dump frame: spheres (dim 3) or disks (dim 2) in
/// a periodic, possibly triclinic cell. Arrays are copies in the file's row order.
#[pyclass(module = "powerjam", frozen)]
struct Packing {
    loaded: Loaded,
}

#[pymethods]
impl Packing {
    /// 2 (disks) or 3 (spheres).
    #[getter]
    fn dim(&self) -> usize {
        self.loaded.packing.dim()
    }

    /// LAMMPS atom ids (int64, N).
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        powerjam::with_packing!(&self.loaded.packing, p => p.ids.iter().map(|&i| i as i64).collect::<Vec<_>>())
            .into_pyarray(py)
    }

    /// LAMMPS atom types (int64, N).
    #[getter]
    fn types<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        powerjam::with_packing!(&self.loaded.packing, p => p.types.iter().map(|&i| i as i64).collect::<Vec<_>>())
            .into_pyarray(py)
    }

    /// Diameters (float64, N).
    #[getter]
    fn diameters<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        powerjam::with_packing!(&self.loaded.packing, p => p.diameters.clone()).into_pyarray(py)
    }

    /// Cartesian positions (float64, N × dim).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        powerjam::with_packing!(&self.loaded.packing, p => rows(&p.positions)).into_pyarray(py)
    }

    /// The cell matrix H (float64, dim × dim): its columns are the edge vectors a, b (, c);
    /// upper triangular as in LAMMPS (a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz)).
    #[getter]
    fn cell<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        powerjam::with_packing!(&self.loaded.packing, p => {
            let h = p.cell.h();
            let d = h.nrows();
            Array2::from_shape_fn((d, d), |(i, j)| h[(i, j)])
        })
        .into_pyarray(py)
    }

    /// The cell's lower corner (xlo, ylo, zlo) (float64, dim).
    #[getter]
    fn origin<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        powerjam::with_packing!(&self.loaded.packing, p => p.cell.lo().iter().copied().collect::<Vec<_>>())
            .into_pyarray(py)
    }

    /// Packing fraction ρ: particle volume (area in 2d) over cell volume.
    #[getter]
    fn packing_fraction(&self) -> f64 {
        powerjam::with_packing!(&self.loaded.packing, p => p.packing_fraction())
    }

    /// Timestep of the dump frame (None for a data file).
    #[getter]
    fn timestep(&self) -> Option<u64> {
        self.loaded.timestep
    }

    /// The file it was read from.
    #[getter]
    fn path(&self) -> String {
        self.loaded.source.display().to_string()
    }

    /// Per-atom dump columns beyond what the packing models (e.g. `c_rattlers`), as a dict of
    /// float64 arrays in the packing's order.
    #[getter]
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, v) in &self.loaded.extra {
            d.set_item(name, v.clone().into_pyarray(py))?;
        }
        Ok(d)
    }

    fn __len__(&self) -> usize {
        powerjam::with_packing!(&self.loaded.packing, p => p.len())
    }

    fn __repr__(&self) -> String {
        format!(
            "<powerjam.Packing {}d, {} particles, ρ = {:.4}, from {}{}>",
            self.dim(),
            self.__len__(),
            self.packing_fraction(),
            self.path(),
            self.loaded
                .timestep
                .map(|t| format!(" (timestep {t})"))
                .unwrap_or_default()
        )
    }
}

fn rows<const D: usize>(v: &[powerjam::Vector<D>]) -> Array2<f64> {
    Array2::from_shape_fn((v.len(), D), |(i, a)| v[i][a])
}

/// Reads a LAMMPS data file or one frame of a dump (text, .gz, a `dump.*` series or a
/// per-processor `dump.*.%` set). `frame` is 0-based, negative counts from the end (dumps
/// only); `dim` (2 or 3) overrides the detection, as `--dim` does.
#[pyfunction]
#[pyo3(signature = (path, frame = -1, dim = None))]
fn read(py: Python<'_>, path: PathBuf, frame: i64, dim: Option<u8>) -> PyResult<Packing> {
    if let Some(d) = dim {
        if !(2..=3).contains(&d) {
            return Err(PyValueError::new_err(format!(
                "dim = {d}: powerjam reads 2d (disks) and 3d (spheres) packings"
            )));
        }
    }
    let args = InputArgs {
        input: path,
        // -1 is the default last frame, which a data file also accepts
        frame: (frame != -1).then_some(frame),
        dim,
    };
    let loaded = py.detach(|| args.load()).map_err(any_to_py)?;
    Ok(Packing { loaded })
}

/// The radially averaged static structure factor on the packing's cell, as `powerjam sq`
/// computes it with the same settings: a dict of numpy arrays `q` (mean |q| of each bin),
/// `S`, `S_err` (standard error; NaN for a one-vector bin), `count` (vectors per bin) and the
/// bin edges `q_lo`, `q_hi`. `method` is nufft, direct, cic or tsc; `weights` unit or
/// volume. `exclude_rattlers` leaves out the particles flagged in a dump column whose name
/// contains "ratt", or, without one, those found from the contacts (see `rattlers`).
#[pyfunction]
#[pyo3(signature = (p, qmax = 10.0, method = "nufft", exclude_rattlers = false, qmin = 0.0,
    tol = 1e-6, bins_per_decade = 10.0, weights = "unit", seed = 1, max_memory = 4u64 << 30))]
#[allow(clippy::too_many_arguments)]
fn structure_factor<'py>(
    py: Python<'py>,
    p: &Packing,
    qmax: f64,
    method: &str,
    exclude_rattlers: bool,
    qmin: f64,
    tol: f64,
    bins_per_decade: f64,
    weights: &str,
    seed: u64,
    max_memory: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let method = match method {
        "nufft" => Method::Nufft,
        "direct" => Method::Direct,
        "cic" => Method::Cic,
        "tsc" => Method::Tsc,
        m => {
            return Err(PyValueError::new_err(format!(
                "method = {m:?}: expected \"nufft\", \"direct\", \"cic\" or \"tsc\""
            )))
        }
    };
    let weights = match weights {
        "unit" => Weights::Unit,
        "volume" => Weights::Volume,
        w => {
            return Err(PyValueError::new_err(format!(
                "weights = {w:?}: expected \"unit\" (b = 1, the paper) or \"volume\" (b = D^d)"
            )))
        }
    };
    let sf = StructureFactor {
        method,
        tol,
        q_min: qmin,
        q_max: qmax,
        binning: Binning::Log {
            per_decade: bins_per_decade,
        },
        seed,
        max_memory: Some(max_memory),
        ..StructureFactor::default()
    };
    let loaded = &p.loaded;
    let res = py
        .detach(|| -> anyhow::Result<_> {
            let flags = if exclude_rattlers {
                match powerjam::app::sq::rattler_flags(loaded)? {
                    Some((_, f)) => Some(f),
                    None => Some(powerjam::with_packing!(&loaded.packing, p =>
                        powerjam::contacts::rattler_flags(p, None))?),
                }
            } else {
                None
            };
            let r = powerjam::with_packing!(&loaded.packing, p => sq_of(p, &sf, &weights, flags))?;
            Ok(r)
        })
        .map_err(any_to_py)?;
    let col = |f: &dyn Fn(&powerjam::sq::SqBin) -> f64| {
        res.bins
            .iter()
            .map(f)
            .collect::<Vec<f64>>()
            .into_pyarray(py)
    };
    let d = PyDict::new(py);
    d.set_item("q", col(&|b| b.q))?;
    d.set_item("S", col(&|b| b.s))?;
    d.set_item("S_err", col(&|b| b.s_err.unwrap_or(f64::NAN)))?;
    d.set_item(
        "count",
        res.bins
            .iter()
            .map(|b| b.count as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item("q_lo", col(&|b| b.q_lo))?;
    d.set_item("q_hi", col(&|b| b.q_hi))?;
    Ok(d)
}

fn sq_of<const D: usize>(
    full: &Pk<D>,
    sf: &StructureFactor,
    w: &Weights,
    rattlers: Option<Vec<bool>>,
) -> anyhow::Result<powerjam::sq::SqResult> {
    let subset;
    let p = match rattlers {
        Some(flags) => {
            anyhow::ensure!(
                flags.len() == full.len(),
                "rattler flags for {} of {} particles",
                flags.len(),
                full.len()
            );
            let keep: Vec<bool> = flags.iter().map(|r| !r).collect();
            subset = full.subset(&keep);
            anyhow::ensure!(
                !subset.is_empty(),
                "every particle is a rattler; nothing is left for S(q)"
            );
            &subset
        }
        None => full,
    };
    Ok(sf.compute(p, w)?)
}

/// Rattler flags (bool array in the packing's order), as `powerjam rattlers` finds them:
/// particles are peeled while they have fewer than `zmin` (default dim + 1) contacts with
/// the rest; a contact is an overlap δ = (Dᵢ+Dⱼ)/2 − |rᵢⱼ| > tol.
#[pyfunction]
#[pyo3(signature = (p, zmin = None, tol = 0.0))]
fn rattlers<'py>(
    py: Python<'py>,
    p: &Packing,
    zmin: Option<usize>,
    tol: f64,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let packing = &p.loaded.packing;
    let flags = py.detach(|| -> powerjam::Result<Vec<bool>> {
        fn of<const D: usize>(
            p: &Pk<D>,
            zmin: Option<usize>,
            tol: f64,
        ) -> powerjam::Result<Vec<bool>> {
            let net = ContactNetwork::compute(p, tol)?;
            Ok(Rattlers::compute(&net, zmin.unwrap_or(D + 1))
                .flags()
                .to_vec())
        }
        match packing {
            AnyPacking::Two(p) => of(p, zmin, tol),
            AnyPacking::Three(p) => of(p, zmin, tol),
        }
    });
    Ok(lib(flags)?.into_pyarray(py))
}

/// The fractal dimension d_f from S ~ A q^-d_f, as `powerjam fit` computes it: over
/// qmin ≤ q ≤ qmax (default the paper's 0.08–0.8), or with `auto=True` over the widest range
/// between 2π/λ (`lambda_`; default the smallest q) and `q_hi` where the local slope is
/// constant within `slope_tol` (raises ValueError "no fractal regime" when there is none).
/// Weighted by `S_err` when given, else by `count`. Returns a dict: `d_f`, `uncertainty`,
/// `window` (q_min, q_max) and every other field of `powerjam fit --json`.
#[pyfunction]
#[pyo3(signature = (q, S, S_err = None, count = None, qmin = None, qmax = None, auto = false,
    lambda_ = None, q_hi = 1.0, slope_tol = 0.1, min_decades = 0.6, local_decades = 0.25))]
#[allow(non_snake_case, clippy::too_many_arguments)]
fn fit<'py>(
    py: Python<'py>,
    q: PyArrayLike1<'py, f64, AllowTypeChange>,
    S: PyArrayLike1<'py, f64, AllowTypeChange>,
    S_err: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    count: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    qmin: Option<f64>,
    qmax: Option<f64>,
    auto: bool,
    lambda_: Option<f64>,
    q_hi: f64,
    slope_tol: f64,
    min_decades: f64,
    local_decades: f64,
) -> PyResult<Bound<'py, PyAny>> {
    if auto && (qmin.is_some() || qmax.is_some()) {
        return Err(PyValueError::new_err(
            "auto=True finds the window itself: give either qmin/qmax or auto, not both",
        ));
    }
    let v = |a: &PyArrayLike1<'py, f64, AllowTypeChange>| a.as_array().to_vec();
    let curve = lib(Curve::from_slices(
        &v(&q),
        &v(&S),
        S_err.as_ref().map(v).as_deref(),
        count.as_ref().map(v).as_deref(),
    ))?;
    let fit = py.detach(|| {
        if auto {
            let opts = AutoWindow {
                q_lo: lambda_.map(|l| std::f64::consts::TAU / l),
                q_hi,
                slope_tol,
                min_decades,
                local_decades,
                ..AutoWindow::default()
            };
            auto_fit(&curve, &opts).map(|(f, _)| f)
        } else {
            // the command's paper default window
            fit_power_law(&curve, qmin.unwrap_or(0.08), qmax.unwrap_or(0.8))
        }
    });
    let fit = lib(fit)?;
    // through JSON so that every field of the library's fit reaches Python as the CLI prints it
    let text = serde_json::to_string(&fit).map_err(|e| Error::new_err(e.to_string()))?;
    let d = py.import("json")?.call_method1("loads", (text,))?;
    let (lo, hi) = (d.get_item("q_min")?, d.get_item("q_max")?);
    d.set_item("window", (lo, hi))?;
    Ok(d)
}

#[pymodule]
#[pyo3(name = "powerjam")]
fn powerjam_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("Error", m.py().get_type::<Error>())?;
    m.add("ParseError", m.py().get_type::<ParseError>())?;
    m.add_class::<Packing>()?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(structure_factor, m)?)?;
    m.add_function(wrap_pyfunction!(rattlers, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    Ok(())
}
