//! Proof at link time that the entry points firmware uses have no panic path: every
//! constructor and per-sample call of omni-core in f32, on inputs hidden from the optimiser
//! by `black_box` (so nothing is folded to a constant and no branch is removed because of a
//! known value), with a panic handler that calls a symbol nobody defines. The program links
//! only if the optimiser removed every call to the panic handler, that is, if no input can
//! make these functions panic. Errors are values here: each `Result` is inspected and the
//! program goes on, as firmware would. Built with omni-core's feature `serde`, it also loads
//! a configuration from bytes it cannot see, as firmware reads its tuning from flash
//! (postcard, straight into `ControllerConfig` and through `UncheckedConfig`).
#![no_std]
#![no_main]

use core::hint::black_box;
use core::panic::PanicInfo;

use cortex_m_rt::entry;
use omni_core::calibration::{CalibrationConfig, ReferenceWindow, WheelCalibration};
use omni_core::nalgebra::SVector;
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{
    Acceleration, AllocationMode, Allocator, Command, Controller, ControllerConfig, EstimatorConfig, Frame, Layout,
    Measurements, Odometry, Pose, PoseEstimator, PoseFix, Robot, Twist, UncheckedConfig, Wheel,
};

/// A number the optimiser cannot know.
fn x(v: f32) -> f32 {
    black_box(v)
}

fn speeds<const N: usize>(base: f32) -> SVector<f32, N> {
    SVector::from_fn(|k, _| x(base + k as f32))
}

fn twist() -> Twist<f32> {
    Twist::new(x(1.0), x(0.5), x(2.0))
}

/// The kinematics and dynamics of one layout, every per-sample call.
fn per_sample<const N: usize>(layout: Layout<f32, N>) {
    let m = layout.wheel_speeds(&twist());
    black_box(layout.twist(&m));
    black_box(layout.slip_residual(&speeds::<N>(0.5)));
    black_box(layout.make_consistent(&speeds::<N>(0.25)));
    black_box(layout.is_consistent(&m, x(0.01)));
    black_box(layout.kernel_vector(black_box(1)));
    black_box(layout.projector());
    if let Ok(robot) = Robot::with_alpha(layout.clone(), x(2.5), x(0.5)) {
        let robot = robot.clone().with_wheel_mass(x(0.02)).unwrap_or(robot);
        let a = Acceleration::new(x(1.0), x(-0.5), x(3.0));
        let f = robot.forces(&a);
        black_box(robot.accelerations(&f));
        black_box(robot.wheel_speed_increments(&f, x(0.001)));
        black_box(robot.acceleration_for(&a, &twist()));
        let mut allocator = Allocator::new(&robot);
        allocator.set_healthy(core::array::from_fn(|k| black_box(k != 1)));
        for mode in [AllocationMode::LeastEnergy, AllocationMode::LeastPeak] {
            black_box(allocator.allocate(&a, &SVector::from_element(x(2.0)), black_box(mode)));
        }
    }
    if let Ok(robot) = Robot::with_inertia(layout.clone(), x(2.5), x(0.02)) {
        black_box(robot.forces(&Acceleration::new(x(0.1), x(0.2), x(0.3))));
    }
    if let Ok(mut odometry) = Odometry::new(Pose { x: x(0.0), y: x(0.0), heading: x(0.1) }, x(0.5)) {
        odometry.update(&layout.twist(&m), x(0.001), black_box(Some(x(2.0))));
        black_box(odometry.reset(Pose { x: x(1e30), y: x(2.0), heading: x(3e9) })).ok();
        black_box(odometry.pose());
    }
    estimation(&layout, &m);
    calibration(&layout, &m);
}

fn estimation<const N: usize>(layout: &Layout<f32, N>, m: &SVector<f32, N>) {
    let pose = Pose { x: x(0.0), y: x(0.0), heading: x(0.0) };
    let Ok(mut e) = PoseEstimator::<f32, N, 16>::new(layout, EstimatorConfig::default(), pose, x(0.01), x(0.01)) else {
        return;
    };
    let residual = layout.slip_residual(m);
    black_box(e.update(m, &residual, black_box(Some(x(2.0))), x(0.001)));
    let fix = PoseFix { pose, age: x(0.03), position_std: x(0.002), heading_std: x(0.01) };
    black_box(e.fuse_pose(&fix));
    black_box(e.estimate());
}

fn calibration<const N: usize>(layout: &Layout<f32, N>, m: &SVector<f32, N>) {
    if let Ok(mut c) = WheelCalibration::new(layout, CalibrationConfig::default()) {
        black_box(c.update(m, &twist(), black_box(false)));
        black_box(c.wheel(black_box(2)));
        black_box(c.radius_scales());
        black_box(c.corrected_layout(layout).is_ok());
    }
    if let Ok(mut w) = ReferenceWindow::<f32, N, 8>::new(x(0.2)) {
        w.add_wheel_sample(x(0.001), x(0.001), m, black_box(false));
        black_box(w.add_frame(x(0.001), Pose { x: x(0.0), y: x(0.0), heading: x(0.0) }));
    }
}

/// The controller built from the preset configuration, stepped with every kind of input.
fn controller() {
    let Ok(robot) = small_size_robot::<f32>() else { return };
    let Ok(mut config) = small_size_controller(&robot) else { return };
    config.limits.max_wheel_speed = x(config.limits.max_wheel_speed);
    let Ok(mut c) = Controller::new(robot, config) else { return };
    black_box(c.set_healthy(core::array::from_fn(|k| black_box(k != 3))));
    let command = Command {
        twist: twist(),
        frame: black_box(Frame::Field),
        center_of_rotation: omni_core::nalgebra::Vector2::new(x(0.05), x(0.0)),
    };
    let measurements = Measurements { wheel_speeds: speeds::<4>(0.1), gyro_rate: black_box(Some(x(1.0))) };
    black_box(c.step(black_box(Some(command)), &measurements, x(0.001)));
    black_box(c.step(black_box(None), &measurements, x(0.001)));
    black_box(c.reset_pose(Pose { x: x(1.0), y: x(2.0), heading: x(3.0) })).ok();
    black_box(c.pose());
}

/// A page of flash whose contents the optimiser cannot know.
static FLASH: [u8; 1024] = [0; 1024];

/// A stored configuration loaded from bytes, both ways firmware may do it, and a controller
/// built from it.
fn stored_configuration() {
    let Some(bytes) = FLASH.get(..black_box(700)) else { return };
    let bytes: &[u8] = black_box(bytes);
    if let Ok(config) = postcard::from_bytes::<ControllerConfig<f32, 4>>(bytes)
        && let Ok(robot) = small_size_robot::<f32>()
    {
        black_box(Controller::new(robot, config).is_ok());
    }
    if let Ok(unchecked) = postcard::from_bytes::<UncheckedConfig<f32, 4>>(bytes) {
        black_box(unchecked.validate().is_ok());
    }
}

#[entry]
fn main() -> ! {
    let d = [x(0.1); 4];
    if let Ok(l) = Layout::<f32, 4>::symmetric4(x(0.5), x(0.08)) {
        per_sample(l);
    }
    if let Ok(l) = Layout::<f32, 4>::asymmetric4(x(0.5), x(0.7), x(0.08)) {
        per_sample(l);
    }
    if let Ok(l) = Layout::<f32, 4>::mecanum(x(0.12), x(0.1)) {
        per_sample(l);
    }
    if let Ok(l) = Layout::<f32, 3>::regular(x(0.09), x(0.0)) {
        per_sample(l);
    }
    if let Ok(l) = Layout::<f32, 6>::regular(x(0.12), x(0.5)) {
        per_sample(l);
    }
    if let Ok(l) = Layout::<f32, 4>::radial([x(0.5), x(2.6), x(3.7), x(5.8)], d, [x(0.0); 4]) {
        per_sample(l);
    }
    if let Ok(l) = Layout::<f32, 4>::from_wheels(core::array::from_fn(|k| Wheel::radial(x(k as f32), x(0.08), x(0.0))))
    {
        per_sample(l);
    }
    controller();
    stored_configuration();
    #[cfg(feature = "panic-path")]
    {
        let table = [1u8, 2, 3, 4];
        black_box(table[black_box(7)]);
    }
    loop {
        core::hint::spin_loop();
    }
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    unsafe extern "C" {
        /// Defined nowhere: referenced only if a panic path survived.
        fn omni_core_panic_path_survived_optimisation() -> !;
    }
    // SAFETY: never called in a program that links.
    unsafe { omni_core_panic_path_survived_optimisation() }
}
