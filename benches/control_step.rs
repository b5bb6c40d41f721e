//! Wall-time benchmarks of the per-sample calls and the control step (criterion), each
//! against a baseline in the same run: the kinematics against the textbook way (an SVD
//! pseudoinverse in heap matrices, computed once, then applied per sample), the control
//! step's allocation modes against each other.
//!
//! `cargo bench --bench control_step`. Instruction counts on the Cortex-M4F come from the
//! firmware program (`firmware/`, QEMU icount), not from here.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use omni::nalgebra::{DMatrix, DVector, Vector4};
use omni::presets::{small_size_controller, small_size_robot};
use omni::{AllocationMode, Command, ControlMode, Controller, Layout, Measurements, Twist};

fn kinematics(c: &mut Criterion) {
    let layout = Layout::<f64, 4>::symmetric4(30f64.to_radians(), 0.08).expect("valid layout");
    let m = Vector4::new(1.2, -0.4, -0.9, 0.8);
    let mut g = c.benchmark_group("kinematics, N = 4, f64");
    g.bench_function("omni: twist + slip residual (static D+)", |b| {
        b.iter(|| {
            let m = black_box(&m);
            (layout.twist(m), layout.slip_residual(m))
        })
    });
    // Baseline: D+ from nalgebra's SVD in dynamic (heap) matrices, applied per sample.
    let d = DMatrix::from_row_slice(4, 3, layout.velocity_coupling().transpose().as_slice());
    let d_pinv = d.clone().pseudo_inverse(1e-12).expect("rank 3");
    let md = DVector::from_column_slice(m.as_slice());
    g.bench_function("baseline: dynamic matrices (heap), twist + residual", |b| {
        b.iter(|| {
            let m = black_box(&md);
            let v = &d_pinv * m;
            let r = m - &d * &v;
            (v, r)
        })
    });
    g.finish();
}

fn control_step(c: &mut Criterion) {
    let robot = small_size_robot::<f32>().expect("robot");
    let base = small_size_controller(&robot).expect("config");
    let mut g = c.benchmark_group("control step, N = 4, f32");
    for (name, mode, allocation) in [
        ("decoupled, least energy", ControlMode::Decoupled, AllocationMode::LeastEnergy),
        ("decoupled, least peak", ControlMode::Decoupled, AllocationMode::LeastPeak),
        ("per-wheel PIDs", ControlMode::PerWheel, AllocationMode::LeastEnergy),
    ] {
        let mut cfg = base;
        cfg.mode = mode;
        cfg.allocation = allocation;
        cfg.command_timeout = 1e9;
        let mut ctl = Controller::new(robot.clone(), cfg).expect("controller");
        let meas =
            Measurements { wheel_speeds: robot.layout().wheel_speeds(&Twist::new(0.8, 0.3, 1.0)), gyro_rate: None };
        let _first = ctl.step(Some(Command::body(Twist::new(1.0, 0.5, 2.0))), &meas, 0.001);
        g.bench_function(name, |b| b.iter(|| ctl.step(None, black_box(&meas), 0.001)));
    }
    g.finish();
}

criterion_group!(benches, kinematics, control_step);
criterion_main!(benches);
