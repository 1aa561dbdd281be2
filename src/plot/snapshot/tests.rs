//! Tests of the snapshot: geometry, raster and files.

use super::raster::*;
use super::render::*;
use super::*;
use crate::cell::Cell;

#[test]
fn slab_strings() {
    assert_eq!(Slab::parse("1:2.5").unwrap(), Slab { z0: 1.0, z1: 2.5 });
    assert_eq!(Slab::parse(" 3 : 3 ").unwrap().mid(), 3.0);
    for bad in ["", "1", "2:1", "a:b", "1:2:3", "nan:1", "1:inf"] {
        let e = Slab::parse(bad).unwrap_err();
        assert!(e.contains("z0:z1"), "{bad}: {e}");
    }
}

#[test]
fn image_ranges_cover_the_copies_that_reach_the_cell() {
    assert_eq!(image_range(0.5, 0.1), 0..=0);
    assert_eq!(image_range(0.05, 0.1), 0..=1);
    assert_eq!(image_range(0.95, 0.1), -1..=0);
    let r: Vec<i64> = image_range(0.5, 1.2).collect();
    assert_eq!(r, vec![-1, 0, 1]);
}

#[test]
fn colour_bar_ticks() {
    assert_eq!(bar_ticks(1.0, 32.0), vec![1.0, 2.0, 5.0, 10.0, 20.0]);
    assert_eq!(bar_ticks(1.0, 5.0), vec![1.0, 2.0, 5.0]);
    assert_eq!(bar_ticks(1.0, 4.5), vec![1.0, 2.0, 3.0, 4.0]);
    assert_eq!(bar_ticks(1.2, 1.3), vec![1.2, 1.3]);
}

#[test]
fn band_ranges_stay_inside_the_picture() {
    assert_eq!(band_range(-5.0, 3.0, 4), 0..1);
    assert_eq!(band_range(40.0, 70.0, 4), 1..3);
    assert_eq!(band_range(200.0, 300.0, 4), 4..4);
    assert_eq!(band_range(-9.0, -2.0, 4), 0..0);
}

#[test]
fn the_axes_plotters_draws_frame_the_rasterised_cell() {
    let cell = Cell::<2>::new(Vector::zeros(), Vector::<2>::new(10.0, 6.0), &[2.0]).unwrap();
    let p = Packing::new(cell, vec![Vector::<2>::new(3.0, 3.0)], vec![1.0]);
    let snap = Snapshot::new(&p, &SnapshotOptions::default()).unwrap();
    let l = snap.layout();
    let mut text = String::new();
    let root = SVGBackend::with_string(&mut text, (l.width, l.height)).into_drawing_area();
    let area = root.clone().shrink(
        (l.left - LEFT + 8, l.top),
        (l.plot_w + LEFT - 8, l.plot_h + BOTTOM - 8),
    );
    let chart = ChartBuilder::on(&area)
        .set_label_area_size(LabelAreaPosition::Left, LEFT - 8)
        .set_label_area_size(LabelAreaPosition::Bottom, BOTTOM - 8)
        .build_cartesian_2d(l.x0..l.x1(), l.y0()..l.y1)
        .unwrap();
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    assert_eq!(xr, l.left as i32..(l.left + l.plot_w) as i32);
    assert_eq!(yr, l.top as i32..(l.top + l.plot_h) as i32);
    // x from −0 (no negative tilt) to lx + xy, at one scale on both axes
    assert!((l.scale - l.plot_w as f64 / 12.0).abs() < 1e-12);
    assert_eq!(l.plot_h, (6.0 * l.scale).round() as u32);
}
