//! `plot snapshot` of 2d packings: files that decode, disks at the right pixels, periodic
//! images, rattler colours (given and computed), contact lines, `radius` dumps.

use std::path::Path;
use std::process::Command;

use nalgebra::Vector2;
use powerjam::cell::Cell;
use powerjam::packing::Packing;
use powerjam::plot::snapshot::{
    Layout, RattlerSource, Snapshot, SnapshotOptions, BACKGROUND, CONTACT_COLOR, RATTLER_COLOR,
};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_powerjam"));
    c.env("POWERJAM_NO_PROGRESS", "1");
    c
}

/// Decoded RGB pixels of a PNG.
struct Image {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

impl Image {
    fn read(path: &Path) -> Image {
        let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb, "RGB PNG expected");
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        buf.truncate(info.buffer_size());
        Image {
            w: info.width as usize,
            h: info.height as usize,
            rgb: buf,
        }
    }
    fn at(&self, (x, y): (f64, f64)) -> [u8; 3] {
        let (i, j) = (x.floor() as usize, y.floor() as usize);
        assert!(
            i < self.w && j < self.h,
            "pixel ({i}, {j}) outside the picture"
        );
        let o = (j * self.w + i) * 3;
        [self.rgb[o], self.rgb[o + 1], self.rgb[o + 2]]
    }
}

fn rgb(c: plotters::style::RGBColor) -> [u8; 3] {
    [c.0, c.1, c.2]
}

/// A 20 × 20 cell (tilt `xy`) with three disks: D = 4 at (5, 5), a rattler D = 2 at (14, 12),
/// and D = 3 at (0.5, 10), which crosses the left edge.
fn three_disks(xy: f64) -> Packing<2> {
    let cell = Cell::<2>::new(Vector2::zeros(), Vector2::new(20.0, 20.0), &[xy]).unwrap();
    Packing::new(
        cell,
        vec![
            Vector2::new(5.0, 5.0),
            Vector2::new(14.0, 12.0),
            Vector2::new(0.5, 10.0),
        ],
        vec![4.0, 2.0, 3.0],
    )
}

fn options(rattlers: RattlerSource) -> SnapshotOptions {
    SnapshotOptions {
        rattlers,
        title: "test".into(),
        ..SnapshotOptions::default()
    }
}

#[test]
fn disks_land_on_their_pixels_with_periodic_images_and_rattler_colour() {
    let dir = tempfile::tempdir().unwrap();
    let p = three_disks(0.0);
    let snap = Snapshot::new(&p, &options(RattlerSource::Given(vec![false, true, false]))).unwrap();
    let png = dir.path().join("s.png");
    let drawn = snap.save(&png).unwrap();
    assert_eq!(drawn.disks, 3);
    assert_eq!(drawn.images, 4, "the edge-crossing disk is drawn twice");
    let img = Image::read(&png);
    let l: Layout = snap.layout();
    assert_eq!((img.w, img.h), (l.width as usize, l.height as usize));
    let px = |x: f64, y: f64| img.at(l.to_pixel([x, y]));
    // the largest disk takes the top of the colour bar, the D = 3 disk a shade between
    let big = rgb(snap.shade(4.0));
    assert_eq!(big, [254, 232, 37], "viridis top");
    assert_eq!(px(5.0, 5.0), big);
    assert_eq!(px(6.5, 5.0), big);
    assert_eq!(px(5.0, 3.5), big);
    // outside the radius: background
    assert_eq!(px(7.3, 5.0), rgb(BACKGROUND));
    assert_eq!(px(5.0, 7.3), rgb(BACKGROUND));
    assert_eq!(
        px(3.5, 3.5),
        rgb(BACKGROUND),
        "corner of the square around the disk"
    );
    // the rattler
    assert_eq!(px(14.0, 12.0), rgb(RATTLER_COLOR));
    assert_eq!(px(14.6, 12.0), rgb(RATTLER_COLOR));
    // the disk at x = 0.5 and its image at x = 20.5, seen from x = 19
    let mid = rgb(snap.shade(3.0));
    assert_ne!(mid, big);
    assert_eq!(px(0.5, 10.0), mid);
    assert_eq!(px(19.5, 10.0), mid, "periodic image across the right edge");
    assert_eq!(px(19.5, 11.2), rgb(BACKGROUND));
    // no colour leaks past the cell: left of x = 0 is the margin
    let (x0, y) = l.to_pixel([0.0, 10.3]);
    assert_eq!(img.at((x0 - 3.0, y)), rgb(BACKGROUND));
    // the cell is empty elsewhere
    assert_eq!(px(10.0, 18.0), rgb(BACKGROUND));
}

#[test]
fn tilted_cells_wrap_along_the_slanted_edge() {
    // xy = 6: the left edge runs from (0, 0) to (6, 20); a disk at (3.2, 10) sits 0.2 right of
    // it (x_edge = 3 at y = 10) and pokes out by 1.3: its image at (23.2, 10) shows just left
    // of the right edge (x_edge = 23)
    let cell = Cell::<2>::new(Vector2::zeros(), Vector2::new(20.0, 20.0), &[6.0]).unwrap();
    let p = Packing::new(
        cell,
        vec![Vector2::new(3.2, 10.0), Vector2::new(12.0, 5.0)],
        vec![3.0, 1.0],
    );
    let snap = Snapshot::new(&p, &options(RattlerSource::None)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("t.png");
    let drawn = snap.save(&png).unwrap();
    assert_eq!(drawn.images, 3);
    let img = Image::read(&png);
    let l = snap.layout();
    let px = |x: f64, y: f64| img.at(l.to_pixel([x, y]));
    let c = rgb(snap.shade(3.0));
    assert_eq!(px(3.6, 10.0), c);
    assert_eq!(px(22.4, 10.0), c, "image left of the slanted right edge");
    // right of the slanted right edge is outside the cell, though inside the image disk
    assert_eq!(px(23.6, 10.0), rgb(BACKGROUND));
    // left of the slanted left edge likewise
    assert_eq!(px(2.5, 10.0), rgb(BACKGROUND));
    // the bounding box starts at x = 0 and spans 26 length units
    assert!((l.scale - l.plot_w as f64 / 26.0).abs() < 1e-12);
}

#[test]
fn contact_lines_join_touching_centres() {
    // two D = 4 disks overlapping by δ = 0.1, and a third far away
    let cell = Cell::<2>::cube(20.0).unwrap();
    let p = Packing::new(
        cell,
        vec![
            Vector2::new(5.0, 5.0),
            Vector2::new(8.9, 5.0),
            Vector2::new(15.0, 15.0),
        ],
        vec![4.0, 4.0, 1.0],
    );
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(RattlerSource::None);
    opts.contacts = Some(1.0);
    let snap = Snapshot::new(&p, &opts).unwrap();
    assert_eq!(snap.bonds.len(), 1);
    assert!((snap.bonds[0].force - 0.1).abs() < 1e-12, "k_n δ = 0.1");
    assert!((snap.bonds[0].d[0] - 3.9).abs() < 1e-12);
    let png = dir.path().join("c.png");
    snap.save(&png).unwrap();
    let img = Image::read(&png);
    let l = snap.layout();
    let px = |x: f64, y: f64| img.at(l.to_pixel([x, y]));
    let ink = rgb(CONTACT_COLOR);
    assert_eq!(px(6.0, 5.0), ink);
    assert_eq!(px(8.0, 5.0), ink);
    assert_eq!(px(6.0, 5.5), rgb(snap.shade(4.0)), "off the line: the disk");
    // the same picture without contacts has the disk where the line was
    let plain = Snapshot::new(&p, &options(RattlerSource::None)).unwrap();
    let png2 = dir.path().join("plain.png");
    plain.save(&png2).unwrap();
    let img2 = Image::read(&png2);
    assert_eq!(img2.at(l.to_pixel([6.0, 5.0])), rgb(snap.shade(4.0)));
    // doubling k_n doubles the forces, not the picture
    opts.contacts = Some(2.0);
    let twice = Snapshot::new(&p, &opts).unwrap();
    assert!((twice.bonds[0].force - 0.2).abs() < 1e-12);
}

#[test]
fn computed_rattlers_are_the_particles_without_enough_contacts() {
    // no pair touches, so every disk has fewer than d + 1 = 3 contacts: all are rattlers
    let p = three_disks(0.0);
    let snap = Snapshot::new(&p, &options(RattlerSource::Compute)).unwrap();
    assert!(snap.disks.iter().all(|d| d.rattler));
    assert_eq!(snap.rattlers_drawn, 3);
    let none = Snapshot::new(&p, &options(RattlerSource::None)).unwrap();
    assert_eq!(none.rattlers_drawn, 0);
    assert!(!none.rattlers_marked);
}

#[test]
fn svg_holds_one_circle_per_copy_clipped_to_the_cell() {
    let dir = tempfile::tempdir().unwrap();
    let p = three_disks(2.0);
    let mut opts = options(RattlerSource::Given(vec![false, true, false]));
    opts.contacts = Some(1.0);
    let snap = Snapshot::new(&p, &opts).unwrap();
    let svg = dir.path().join("s.svg");
    let drawn = snap.save(&svg).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"), "{}", &text[..80]);
    assert!(text.trim_end().ends_with("</svg>"));
    assert_eq!(text.matches("<circle").count(), drawn.images);
    assert!(text.contains("clip-path=\"url(#cell)\""));
    let red = format!(
        "fill=\"#{:02x}{:02x}{:02x}\"",
        RATTLER_COLOR.0, RATTLER_COLOR.1, RATTLER_COLOR.2
    );
    let red_circles = text
        .lines()
        .filter(|l| l.starts_with("<circle") && l.contains(&red))
        .count();
    assert_eq!(red_circles, 1, "one rattler, drawn once");
    // the first disk's circle sits at its pixel position with its pixel radius
    let l = snap.layout();
    let (cx, cy) = l.to_pixel([5.0, 5.0]);
    let want = format!(
        "cx=\"{cx:.2}\" cy=\"{cy:.2}\" r=\"{:.3}\"",
        2.0 * l.scale - 0.5
    );
    assert!(text.contains(&want), "{want}");
    // the picture is the only file: nothing half-written is left
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn cli_draws_a_radius_dump_and_uses_its_rattler_column() {
    let dir = tempfile::tempdir().unwrap();
    let dump = dir.path().join("r.dump");
    // radius, not diameter; the rattler column flags atom 2 only
    std::fs::write(
        &dump,
        "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp pp\n\
         0 20\n0 20\n-0.5 0.5\nITEM: ATOMS id type radius x y z c_ratt\n\
         1 1 2 5 5 0 0\n2 1 1 14 12 0 1\n3 1 1.5 0.5 10 0 0\n",
    )
    .unwrap();
    let png = dir.path().join("r.png");
    let o = bin()
        .args(["plot", "snapshot"])
        .arg(&dump)
        .arg("-o")
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("column c_ratt") && out.contains("(1 drawn)"),
        "{out}"
    );
    // the CLI's picture is the library's on the same particles
    let fp = powerjam::lammps::dump::read_packing(&dump, None, None).unwrap();
    let powerjam::packing::AnyPacking::Two(p) = fp.packing else {
        panic!("2d expected")
    };
    assert_eq!(p.diameters, vec![4.0, 2.0, 3.0], "radius read as D/2");
    let snap = Snapshot::new(&p, &options(RattlerSource::None)).unwrap();
    let l = snap.layout();
    let img = Image::read(&png);
    assert_eq!((img.w, img.h), (l.width as usize, l.height as usize));
    let px = |x: f64, y: f64| img.at(l.to_pixel([x, y]));
    assert_eq!(px(5.0, 5.0), rgb(snap.shade(4.0)));
    assert_eq!(px(6.5, 5.0), rgb(snap.shade(4.0)), "radius 2, not 1");
    assert_eq!(px(7.3, 5.0), rgb(BACKGROUND));
    assert_eq!(px(14.0, 12.0), rgb(RATTLER_COLOR));
    assert_eq!(px(19.5, 10.0), rgb(snap.shade(3.0)));

    // no rattler column: computed (no contacts at all, so all three are rattlers)
    let plain = dir.path().join("plain.dump");
    let text = std::fs::read_to_string(&dump).unwrap();
    let text = text
        .replace(" c_ratt\n", "\n")
        .replace(" 0 0\n", " 0\n")
        .replace(" 0 1\n", " 0\n");
    std::fs::write(&plain, text).unwrap();
    let o = bin()
        .args(["plot", "snapshot"])
        .arg(&plain)
        .arg("-o")
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("computed") && out.contains("(3 drawn)"),
        "{out}"
    );
    let img = Image::read(&png);
    assert_eq!(img.at(l.to_pixel([5.0, 5.0])), rgb(RATTLER_COLOR));
}

#[test]
fn cli_refuses_unknown_formats_and_slabs_of_2d_packings() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("p.data");
    powerjam::lammps::data::write_data(&data, &three_disks(0.0), "three disks").unwrap();
    let o = bin()
        .args(["plot", "snapshot"])
        .arg(&data)
        .arg("-o")
        .arg(dir.path().join("p.jpg"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains(".png or .svg"));
    let o = bin()
        .args(["plot", "snapshot"])
        .arg(&data)
        .args(["--slab", "0:1", "-o"])
        .arg(dir.path().join("p.png"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("this one is 2d"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // nothing written
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn disks_smaller_than_a_pixel_still_colour_the_pixel_of_their_centre() {
    // at the default width a 200-unit cell is 3.7 pixels per unit: D = 0.05 is 0.19 px wide
    let cell = Cell::<2>::cube(200.0).unwrap();
    let p = Packing::new(
        cell,
        vec![Vector2::new(50.3, 70.6), Vector2::new(150.0, 150.0)],
        vec![0.05, 20.0],
    );
    let snap = Snapshot::new(&p, &options(RattlerSource::None)).unwrap();
    let (_, buf, drawn) = snap.rasterize();
    assert_eq!(drawn.images, 2);
    let l = snap.layout();
    let (x, y) = l.to_pixel([50.3, 70.6]);
    let at = |i: usize, j: usize| {
        let o = (j * l.width as usize + i) * 3;
        [buf[o], buf[o + 1], buf[o + 2]]
    };
    let (i, j) = (x.floor() as usize, y.floor() as usize);
    assert_eq!(at(i, j), rgb(snap.shade(0.05)));
    // and only that pixel
    let coloured = (j - 2..=j + 2)
        .flat_map(|b| (i - 2..=i + 2).map(move |a| (a, b)))
        .filter(|&(a, b)| at(a, b) != rgb(BACKGROUND))
        .count();
    assert_eq!(coloured, 1);
}

#[test]
fn widths_and_stiffnesses_outside_their_range_are_refused() {
    let p = three_disks(0.0);
    let mut o = options(RattlerSource::None);
    o.width = 100;
    let e = Snapshot::new(&p, &o).unwrap_err();
    assert!(e.to_string().contains("400 to 20000 pixels"), "{e}");
    let mut o = options(RattlerSource::None);
    o.contacts = Some(-1.0);
    let e = Snapshot::new(&p, &o).unwrap_err();
    assert!(e.to_string().contains("--kn -1"), "{e}");
    let o = options(RattlerSource::Given(vec![true]));
    let e = Snapshot::new(&p, &o).unwrap_err();
    assert!(
        e.to_string().contains("1 rattler flags for 3 particles"),
        "{e}"
    );
}
