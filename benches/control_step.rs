//! Wall-time benchmarks (criterion) of the per-sample calls and the full control step, each
//! against baselines measured in the same run:
//!
//! - the kinematics against the textbook way (an SVD pseudoinverse in heap matrices,
//!   computed once, then applied per sample);
//! - the full step for N = 3, 4, 6 in f32 and f64, and for N = 4 in f32 each configuration
//!   the firmware times, against a **floor kernel** (the least arithmetic such a step
//!   needs: the twist estimate `D+ m`, the residual `m - D D+ m`, a PI on the twist error,
//!   the allocation `C+ a`, a clamp, the voltage feedforward) and a **naive step** (the same
//!   kernel computing `D+` and `C+` by an SVD every tick, as a controller without closed
//!   forms would).
//!
//! `cargo bench --bench control_step` (the bench profile has LTO and one codegen unit).
//! Instruction counts on the Cortex-M4F come from the firmware program (`firmware/`,
//! QEMU icount), not from here; docs/PERFORMANCE.md has both.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use omni::controller::LoadTransfer;
use omni::nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2, Vector3, Vector4};
use omni::presets::{COM_HEIGHT, MU, small_size_controller, small_size_robot};
use omni::{
    AllocationMode, Command, ControlMode, Controller, ControllerConfig, Frame, Layout, Measurements, Real, Robot, Twist,
};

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

/// The preset's configuration carried over to `N` wheels (the same motor on every wheel).
fn config<T: Real, const N: usize>() -> ControllerConfig<T, N> {
    let p = small_size_controller(&small_size_robot::<T>().expect("preset robot")).expect("preset config");
    ControllerConfig {
        mode: p.mode,
        translation: p.translation,
        rotation: p.rotation,
        wheel: p.wheel,
        translation_every: p.translation_every,
        rotation_every: p.rotation_every,
        limits: p.limits,
        traction_limits: SVector::from_element(p.traction_limits[0]),
        load_transfer: None,
        allocation: p.allocation,
        motors: [p.motors[0]; N],
        slip: p.slip,
        command_timeout: nalgebra_convert(1e9),
        gyro_weight: p.gyro_weight,
        plausibility: p.plausibility,
        motor_monitor: p.motor_monitor,
        velocity_observer: p.velocity_observer,
    }
}

fn nalgebra_convert<T: Real>(x: f64) -> T {
    omni::nalgebra::convert(x)
}

/// A controller of `N` regular wheels (N = 4: the preset robot) at cruise, stepped once.
fn controller<T: Real, const N: usize>(
    edit: impl Fn(&mut ControllerConfig<T, N>),
) -> (Controller<T, N>, Measurements<T, N>) {
    let c = nalgebra_convert::<T>;
    let robot = if N == 4 {
        let p = small_size_robot::<T>().expect("preset robot");
        Robot::with_alpha(
            Layout::<T, N>::from_wheels(core::array::from_fn(|k| p.layout().wheels()[k % 4])).expect("layout"),
            p.mass(),
            p.alpha(),
        )
        .expect("robot")
    } else {
        Robot::with_alpha(Layout::<T, N>::regular(c(0.09), c(0.3)).expect("layout"), c(2.5), c(0.5)).expect("robot")
    };
    let mut cfg = config::<T, N>();
    edit(&mut cfg);
    let mut ctl = Controller::new(robot.clone(), cfg).expect("controller");
    let meas = Measurements {
        wheel_speeds: robot.layout().wheel_speeds(&Twist::new(c(0.4), c(0.2), c(0.8))),
        gyro_rate: None,
    };
    let _ = ctl.step(Some(Command::body(Twist::new(c(0.5), c(0.25), c(1.0)))), &meas, c(0.001));
    (ctl, meas)
}

/// What the floor kernel and the naive step need of a robot.
struct Kernel<const N: usize> {
    d: SMatrix<f32, N, 3>,
    d_pinv: SMatrix<f32, 3, N>,
    c: SMatrix<f32, 3, N>,
    c_pinv: SMatrix<f32, N, 3>,
    limit: f32,
    ohm_per_newton: f32,
    volt_per_speed: f32,
    integral: Vector3<f32>,
}

impl<const N: usize> Kernel<N> {
    fn new(robot: &Robot<f32, N>) -> Self {
        Self {
            d: *robot.layout().velocity_coupling(),
            d_pinv: *robot.layout().velocity_coupling_pinv(),
            c: *robot.force_coupling(),
            c_pinv: *robot.force_coupling_pinv(),
            limit: 5.0,
            ohm_per_newton: 0.1,
            volt_per_speed: 2.0,
            integral: Vector3::zeros(),
        }
    }

    /// The least a control step computes, given `D+` and `C+`.
    fn step_with(
        &mut self,
        d_pinv: &SMatrix<f32, 3, N>,
        c_pinv: &SMatrix<f32, N, 3>,
        m: &SVector<f32, N>,
        reference: &Vector3<f32>,
    ) -> SVector<f32, N> {
        let v = d_pinv * m;
        let residual = m - self.d * v;
        let error = reference - v;
        self.integral += error * 0.001;
        let a = error * 25.0 + self.integral * 2.0;
        let f = (c_pinv * a).map(|x| x.clamp(-self.limit, self.limit));
        f * self.ohm_per_newton + (m - residual) * self.volt_per_speed
    }

    fn floor(&mut self, m: &SVector<f32, N>, reference: &Vector3<f32>) -> SVector<f32, N> {
        let (d_pinv, c_pinv) = (self.d_pinv, self.c_pinv);
        self.step_with(&d_pinv, &c_pinv, m, reference)
    }

    /// The kernel with both pseudoinverses by an SVD of heap matrices every tick.
    fn naive(&mut self, m: &SVector<f32, N>, reference: &Vector3<f32>) -> SVector<f32, N> {
        let d = DMatrix::from_iterator(N, 3, self.d.iter().copied());
        let c = DMatrix::from_iterator(3, N, self.c.iter().copied());
        let d_pinv = d.pseudo_inverse(1e-6).expect("rank 3");
        let c_pinv = c.pseudo_inverse(1e-6).expect("rank 3");
        let d_pinv = SMatrix::<f32, 3, N>::from_iterator(d_pinv.iter().copied());
        let c_pinv = SMatrix::<f32, N, 3>::from_iterator(c_pinv.iter().copied());
        self.step_with(&d_pinv, &c_pinv, m, reference)
    }
}

fn full_step<T: Real, const N: usize>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
) {
    let (mut ctl, meas) = controller::<T, N>(|_| {});
    let dt = nalgebra_convert::<T>(0.001);
    g.bench_function(name, |b| b.iter(|| ctl.step(None, black_box(&meas), dt)));
}

fn control_step(c: &mut Criterion) {
    let robot = small_size_robot::<f32>().expect("robot");
    let m = robot.layout().wheel_speeds(&Twist::new(0.4, 0.2, 0.8));
    let reference = Vector3::new(0.5, 0.25, 1.0);
    let mut g = c.benchmark_group("control step, N = 4, f32");
    let mut k = Kernel::new(&robot);
    g.bench_function("baseline: floor kernel (D+ m, residual, PI, C+ a, clamp, feedforward)", |b| {
        b.iter(|| k.floor(black_box(&m), black_box(&reference)))
    });
    let mut k = Kernel::new(&robot);
    g.bench_function("baseline: naive step (the kernel with D+ and C+ by SVD every tick)", |b| {
        b.iter(|| k.naive(black_box(&m), black_box(&reference)))
    });
    type Edit = fn(&mut ControllerConfig<f32, 4>);
    let configurations: [(&str, Edit); 7] = [
        ("decoupled, least energy (default)", |_| {}),
        ("the default without the motor monitor (what it costs)", |c| c.motor_monitor = None),
        ("the default without the velocity observer (what it costs)", |c| c.velocity_observer = None),
        ("decoupled, least peak", |c| c.allocation = AllocationMode::LeastPeak),
        ("per-wheel PIDs", |c| c.mode = ControlMode::PerWheel),
        ("load transfer", |c| c.load_transfer = Some(LoadTransfer { mu: MU as f32, com_height: COM_HEIGHT as f32 })),
        ("least peak, load transfer (field frame below)", |c| {
            c.allocation = AllocationMode::LeastPeak;
            c.load_transfer = Some(LoadTransfer { mu: MU as f32, com_height: COM_HEIGHT as f32 });
        }),
    ];
    for (name, edit) in configurations {
        let (mut ctl, meas) = controller::<f32, 4>(edit);
        g.bench_function(name, |b| b.iter(|| ctl.step(None, black_box(&meas), 0.001)));
    }
    let (mut ctl, meas) = controller::<f32, 4>(|c| {
        c.allocation = AllocationMode::LeastPeak;
        c.load_transfer = Some(LoadTransfer { mu: MU as f32, com_height: COM_HEIGHT as f32 });
    });
    let field =
        Command { twist: Twist::new(0.5, 0.25, 1.0), frame: Frame::Field, center_of_rotation: Vector2::zeros() };
    g.bench_function("least peak, load transfer, field frame (worst)", |b| {
        b.iter(|| ctl.step(Some(black_box(field)), black_box(&meas), 0.001))
    });
    let (mut ctl, meas) = controller::<f32, 4>(|_| {});
    let _ = ctl.set_healthy([true, false, true, true]);
    g.bench_function("motor 1 failed", |b| b.iter(|| ctl.step(None, black_box(&meas), 0.001)));
    g.finish();

    let mut g = c.benchmark_group("control step by N and scalar (default configuration)");
    full_step::<f32, 3>(&mut g, "N = 3, f32");
    full_step::<f32, 4>(&mut g, "N = 4, f32");
    full_step::<f32, 6>(&mut g, "N = 6, f32");
    full_step::<f64, 3>(&mut g, "N = 3, f64");
    full_step::<f64, 4>(&mut g, "N = 4, f64");
    full_step::<f64, 6>(&mut g, "N = 6, f64");
    g.finish();
}

criterion_group!(benches, kinematics, control_step);
criterion_main!(benches);
