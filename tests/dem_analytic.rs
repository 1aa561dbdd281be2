//! The native engine against closed-form answers.
//!
//! * A head-on collision of two equal spheres under the paper's law (spring `k_n δ`, dashpot
//!   `−M_eff γ_n v_n`, `M_eff = m/2`) is a damped oscillator in the overlap `δ`:
//!   `δ'' + γ_n δ' + ω₀² δ = 0`, `ω₀² = k_n / M_eff`. The contact lasts half a damped period,
//!   `t_c = π / ω_d` with `ω_d = √(ω₀² − γ_n²/4)`, and the normal relative velocity comes out
//!   reversed and scaled by the coefficient of restitution `e = exp(−γ_n t_c / 2)`.
//! * Both barostats change each length by `Δt · L · g (P_αα − p_a)` per step, `g = 1/(τ p_a)`:
//!   `P = p_a` is a fixed point, and under a constant virial (`P ∝ 1/V`) a small relative
//!   deviation `x = ln(L/L*)` of an isotropic box decays as `x ← x (1 − d Δt/τ)`, i.e. at the
//!   rate `d/τ` (to `O(Δt/τ)`).

use powerjam::cell::{Cell, Vector};
use powerjam::dem::barostat::Barostat;
use powerjam::dem::{lammps_mass, BarostatKind, Domain, Engine, EngineOptions};
use powerjam::packing::Packing;
use powerjam::protocol::{stable_tau, JamParams};

/// Two unit spheres on the x axis approaching at relative speed `v0`, in a large fixed box.
fn collision(dt: f64, v0: f64) -> (f64, f64, JamParams) {
    let mut prm = JamParams::paper(3, 1e-4);
    prm.dt = dt;
    prm.tau = stable_tau(3, prm.pressure, dt, prm.kn);
    prm.max_steps = 100_000_000;
    let cell = Cell::<3>::cube(12.0).unwrap();
    let pos = vec![
        Vector::<3>::new(5.0, 6.0, 6.0),
        Vector::<3>::new(6.2, 6.0, 6.0),
    ];
    let mut p = Packing::new(cell, pos, vec![1.0, 1.0]);
    p.velocities = Some(vec![
        Vector::<3>::new(0.5 * v0, 0.0, 0.0),
        Vector::<3>::new(-0.5 * v0, 0.0, 0.0),
    ]);
    let opts = EngineOptions {
        barostat: BarostatKind::None,
        ..Default::default()
    };
    let mut e = Engine::new(&p, &prm, &opts).unwrap();
    let gap = |e: &Engine<3>| {
        let q = e.packing().unwrap();
        let r = q.cell.minimum_image(&(q.positions[1] - q.positions[0]));
        let v = q.velocities.as_ref().unwrap();
        (r.norm() - 1.0, (v[1] - v[0]).dot(&r) / r.norm())
    };
    let (mut start, mut end) = (None, None);
    let mut v_out = f64::NAN;
    for step in 1..2_000_000u64 {
        e.step_once(false).unwrap();
        let (g, vn) = gap(&e);
        if start.is_none() && g < 0.0 {
            start = Some(step);
        }
        if start.is_some() && g >= 0.0 {
            end = Some(step);
            v_out = vn;
            break;
        }
    }
    let (Some(a), Some(b)) = (start, end) else {
        panic!("no complete collision")
    };
    // a step is in contact when its positions overlap: the contact spans (b − a) steps
    ((b - a) as f64 * dt, v_out / v0, prm)
}

#[test]
fn head_on_collision_has_the_damped_oscillator_contact_time_and_restitution() {
    let v0 = 0.05;
    let dt = 2e-4;
    let (t_c, e_measured, prm) = collision(dt, v0);
    let m = lammps_mass(1.0, 1.0);
    let meff = 0.5 * m;
    let w0 = (prm.kn / meff).sqrt();
    let wd = (w0 * w0 - 0.25 * prm.gamma_n * prm.gamma_n).sqrt();
    let t_expected = std::f64::consts::PI / wd;
    let e_expected = (-0.5 * prm.gamma_n * t_expected).exp();
    assert!(
        (t_c - t_expected).abs() <= 2.0 * dt,
        "contact time {t_c} against π/ω_d = {t_expected}"
    );
    assert!(
        (e_measured - e_expected).abs() < 2e-3 * e_expected,
        "restitution {e_measured} against exp(−γ_n t_c/2) = {e_expected}"
    );
    // the law is linear: the contact time does not depend on the impact speed
    let (t_slow, e_slow, _) = collision(dt, 0.5 * v0);
    assert!((t_slow - t_c).abs() <= 2.0 * dt, "{t_slow} vs {t_c}");
    assert!(
        (e_slow - e_measured).abs() < 2e-3,
        "{e_slow} vs {e_measured}"
    );
}

fn barostat_params(dim: usize) -> JamParams {
    let mut prm = JamParams::paper(dim, 1e-4);
    prm.tau = 10.0;
    prm
}

/// The virial (LAMMPS order) that makes every diagonal pressure `w_diag / V`.
fn virial(dim: usize, w_diag: f64) -> [f64; 6] {
    let mut w = [0.0; 6];
    for v in w.iter_mut().take(dim) {
        *v = w_diag;
    }
    w
}

fn check_fixed_point_and_rate<const D: usize>(kind: BarostatKind) {
    let prm = barostat_params(D);
    let cell = Cell::<D>::cube(20.0).unwrap();
    let start = Domain::from_cell(&cell);
    // P = p_a exactly: the box does not move
    let mut b = Barostat::new(kind, &prm, start);
    let w_eq = virial(D, prm.pressure * start.volume());
    let same = b.end_of_step(&start, &w_eq).unwrap().unwrap();
    for a in 0..D {
        assert!((same.prd(a) - start.prd(a)).abs() < 1e-12 * start.prd(a));
    }
    // a box 0.1 % too large under a constant virial relaxes at the rate d/τ
    let l_star = 20.0;
    let x0: f64 = 1e-3;
    let big = Cell::<D>::cube(l_star * x0.exp()).unwrap();
    let mut d = Domain::from_cell(&big);
    let mut b = Barostat::new(kind, &prm, d);
    let w = virial(D, prm.pressure * l_star.powi(D as i32));
    // about three e-foldings
    let steps = (3.0 * prm.tau / (D as f64 * prm.dt)).round() as u64;
    for _ in 0..steps {
        d = b.end_of_step(&d, &w).unwrap().unwrap();
    }
    let x = (d.prd(0) / l_star).ln();
    let t = steps as f64 * prm.dt;
    let rate = -(x / x0).ln() / t;
    // d/τ, as the step map x ← x (1 − d Δt/τ) gives it (the two differ by O(Δt/τ))
    let expected = -(1.0 - D as f64 * prm.dt / prm.tau).ln() / prm.dt;
    assert!((expected * prm.tau / D as f64 - 1.0).abs() < 5e-3);
    assert!(
        (rate / expected - 1.0).abs() < 2e-3,
        "{kind:?} {D}d: relaxation rate {rate} against d/τ = {expected}"
    );
    // isotropic stays isotropic
    for a in 1..D {
        assert!((d.prd(a) / d.prd(0) - 1.0).abs() < 1e-12);
    }
}

#[test]
fn barostats_hold_p_a_fixed_and_relax_at_rate_d_over_tau() {
    for kind in [BarostatKind::DeformPressure, BarostatKind::DeformVariable] {
        check_fixed_point_and_rate::<2>(kind);
        check_fixed_point_and_rate::<3>(kind);
    }
}
