//! `powerjam info FILE`: what a dump or data file holds — frames, timesteps, atom counts, the
//! box (origin, lengths, tilts, H, and how the file wrote it), columns and dimension — as text
//! or `--json`.

use serde::Serialize;

use crate::app::input::InputArgs;
use crate::lammps::dump::{self, DumpBox, DumpReader, Frame};
use crate::lammps::particles::is_dump;
use crate::with_packing;

/// Arguments of `powerjam info`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: InputArgs,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct BoxInfo {
    style: dump::BoxStyle,
    boundary: Vec<String>,
    lo: [f64; 3],
    hi: [f64; 3],
    lengths: [f64; 3],
    /// `xy xz yz`.
    tilts: [f64; 3],
    /// Rows of the upper-triangular cell matrix (columns are the cell vectors).
    h: [[f64; 3]; 3],
    volume: f64,
    tilts_within_half: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    general: Option<dump::GeneralBox>,
}

impl BoxInfo {
    fn new(b: &DumpBox, dim: usize) -> BoxInfo {
        let h = b.h();
        let l = b.lengths();
        BoxInfo {
            style: b.style,
            boundary: b.boundary.clone(),
            lo: b.lo,
            hi: b.hi,
            lengths: l,
            tilts: b.tilt,
            h: [
                [h[(0, 0)], h[(0, 1)], h[(0, 2)]],
                [h[(1, 0)], h[(1, 1)], h[(1, 2)]],
                [h[(2, 0)], h[(2, 1)], h[(2, 2)]],
            ],
            volume: if dim == 2 {
                l[0] * l[1]
            } else {
                l[0] * l[1] * l[2]
            },
            tilts_within_half: b.tilt[0].abs() <= 0.5 * l[0]
                && b.tilt[1].abs() <= 0.5 * l[0]
                && b.tilt[2].abs() <= 0.5 * l[1],
            general: b.general.clone(),
        }
    }
}

#[derive(Debug, Serialize)]
struct ColumnInfo {
    name: String,
    kind: &'static str,
}

#[derive(Debug, Serialize)]
struct FrameSummary {
    index: usize,
    timestep: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    time: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    units: Option<String>,
    atoms: usize,
    dimension: usize,
    #[serde(rename = "box")]
    box_: BoxInfo,
    columns: Vec<ColumnInfo>,
    #[serde(skip_serializing_if = "Option::is_none")]
    coordinates: Option<dump::CoordinateSource>,
    image_flags: bool,
}

#[derive(Debug, Serialize)]
struct DumpInfo {
    file: String,
    format: &'static str,
    gzip: bool,
    files: usize,
    bytes: u64,
    frames: usize,
    timesteps: Vec<u64>,
    atoms_per_frame: Vec<u64>,
    frame: FrameSummary,
}

#[derive(Debug, Serialize)]
struct DataInfo {
    file: String,
    format: &'static str,
    atoms: usize,
    atom_types: u32,
    dimension: usize,
    #[serde(rename = "box")]
    box_: BoxInfo,
    velocities: bool,
    image_flags: bool,
    /// Packing fraction ρ.
    rho: f64,
    diameter_min: f64,
    diameter_max: f64,
}

fn frame_summary(f: &Frame, dim: Option<usize>) -> FrameSummary {
    let dimension = dim.unwrap_or_else(|| f.detect_dimension());
    let coords = f.coordinates().ok();
    FrameSummary {
        index: f.index,
        timestep: f.timestep,
        time: f.time,
        units: f.units.clone(),
        atoms: f.len(),
        dimension,
        box_: BoxInfo::new(&f.bbox, dimension),
        columns: f
            .columns
            .iter()
            .map(|c| ColumnInfo {
                name: c.name.clone(),
                kind: c.data.kind(),
            })
            .collect(),
        coordinates: coords.as_ref().map(|c| c.source),
        image_flags: coords.is_some_and(|c| c.images.is_some()),
    }
}

fn fmt3(v: &[f64; 3]) -> String {
    v.iter()
        .map(|x| crate::output::fmt_f64(*x))
        .collect::<Vec<_>>()
        .join(" ")
}

fn print_box(b: &BoxInfo, dim: usize) {
    let boundary = if b.boundary.is_empty() {
        "none written (pre-2009 dump)".to_string()
    } else {
        b.boundary.join(" ")
    };
    println!("box: {:?}, boundary {boundary}", b.style);
    println!("  lo       {}", fmt3(&b.lo));
    println!("  lengths  {}", fmt3(&b.lengths));
    println!(
        "  tilts    xy xz yz = {}{}",
        fmt3(&b.tilts),
        if b.tilts_within_half {
            ""
        } else {
            " (beyond half a length: flip no / box tilt large)"
        }
    );
    println!("  H        {}", fmt3(&b.h[0]));
    println!("           {}", fmt3(&b.h[1]));
    println!("           {}", fmt3(&b.h[2]));
    println!(
        "  {} {}",
        if dim == 2 { "area" } else { "volume" },
        crate::output::fmt_f64(b.volume)
    );
    if let Some(g) = &b.general {
        println!(
            "  general triclinic as written: a = {}, b = {}, c = {}, origin {}",
            fmt3(&g.a),
            fmt3(&g.b),
            fmt3(&g.c),
            fmt3(&g.origin)
        );
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let path = &args.input.input;
    let dim = args.input.dim.map(|d| d as usize);
    if !is_dump(path)? {
        anyhow::ensure!(
            args.input.frame.is_none(),
            "--frame applies to dumps; {} is a data file",
            path.display()
        );
        let loaded = args.input.load()?;
        let p = &loaded.packing;
        let dimension = p.dim();
        let (bx, atoms, types, vel, img, phi, dmin, dmax) = with_packing!(p, q => {
            let b = DumpBox::from_cell(&q.cell);
            (
                b,
                q.len(),
                q.types.iter().copied().max().unwrap_or(0),
                q.velocities.is_some(),
                q.images.is_some(),
                q.rho(),
                q.diameters.iter().copied().fold(f64::INFINITY, f64::min),
                q.diameters.iter().copied().fold(0.0, f64::max),
            )
        });
        let info = DataInfo {
            file: path.display().to_string(),
            format: "data",
            atoms,
            atom_types: types,
            dimension,
            box_: BoxInfo::new(&bx, dimension),
            velocities: vel,
            image_flags: img,
            rho: phi,
            diameter_min: dmin,
            diameter_max: dmax,
        };
        if args.json {
            return crate::app::print_json(&info);
        }
        println!(
            "{}: LAMMPS data file (atom_style sphere), {dimension}d",
            info.file
        );
        println!(
            "atoms: {atoms}, types: {types}, velocities: {}, image flags: {}",
            if vel { "yes" } else { "no" },
            if img { "yes" } else { "no" }
        );
        println!(
            "diameters {} … {}, packing fraction ρ = {:.6}",
            crate::output::fmt_f64(dmin),
            crate::output::fmt_f64(dmax),
            phi
        );
        print_box(&info.box_, dimension);
        return Ok(());
    }
    let headers = dump::scan(path)?;
    anyhow::ensure!(
        !headers.is_empty(),
        "{}: no frames (expected ITEM: TIMESTEP … ITEM: ATOMS)",
        path.display()
    );
    let n = headers.len();
    let k = dump::resolve_frame(path, args.input.frame.unwrap_or(-1), n)?;
    let r = DumpReader::open(path)?;
    let gzip = r.is_gzip_set()?;
    let files = r.file_count();
    let f = dump::read_frame(path, Some(k))?;
    let info = DumpInfo {
        file: path.display().to_string(),
        format: "dump",
        gzip,
        files,
        bytes: dump::file_bytes(path)?,
        frames: n,
        timesteps: headers.iter().map(|h| h.timestep).collect(),
        atoms_per_frame: headers.iter().map(|h| h.natoms).collect(),
        frame: frame_summary(&f, dim),
    };
    if args.json {
        return crate::app::print_json(&info);
    }
    let ts = &info.timesteps;
    println!(
        "{}: LAMMPS dump{}{}, {} frames, timesteps {}{}",
        info.file,
        if gzip { " (gzip)" } else { "" },
        if files > 1 {
            format!(" in {files} files")
        } else {
            String::new()
        },
        n,
        ts[0],
        if n > 1 {
            format!(" … {}", ts[n - 1])
        } else {
            String::new()
        }
    );
    let (amin, amax) = (
        info.atoms_per_frame.iter().min().unwrap(),
        info.atoms_per_frame.iter().max().unwrap(),
    );
    if amin == amax {
        println!("atoms: {amin} in every frame");
    } else {
        println!("atoms: {amin} … {amax} (changes between frames)");
    }
    let fs = &info.frame;
    println!(
        "frame {} (timestep {}{}{}): {} atoms, {}d",
        fs.index,
        fs.timestep,
        fs.time.map(|t| format!(", time {t}")).unwrap_or_default(),
        fs.units
            .as_ref()
            .map(|u| format!(", units {u}"))
            .unwrap_or_default(),
        fs.atoms,
        fs.dimension
    );
    println!(
        "columns: {}",
        fs.columns
            .iter()
            .map(|c| if c.kind == "float" {
                c.name.clone()
            } else {
                format!("{} ({})", c.name, c.kind)
            })
            .collect::<Vec<_>>()
            .join(" ")
    );
    if let Some(c) = fs.coordinates {
        println!(
            "positions from {c:?} coordinates{}",
            if fs.image_flags {
                ", with image flags"
            } else {
                ""
            }
        );
    }
    print_box(&fs.box_, fs.dimension);
    Ok(())
}
