//! The f32 control step against the f64 one (issue 8: speed work must not change
//! behaviour): the same preset robot, the same commands and consistent wheel speeds over 100
//! ticks, random over a proptest; every voltage within 0.05 % of the supply and every force
//! within 0.1 % of the traction limit of the f64 step.

use omni_core::nalgebra::SVector;
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{AllocationMode, Command, ControlMode, Controller, Measurements, Real, Twist};
use proptest::prelude::*;

fn controller<T: Real>(mode: ControlMode, allocation: AllocationMode) -> Controller<T, 4> {
    let robot = small_size_robot::<T>().unwrap();
    let mut cfg = small_size_controller(&robot).unwrap();
    cfg.mode = mode;
    cfg.allocation = allocation;
    Controller::new(robot, cfg).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn the_f32_step_follows_the_f64_step(
        command in prop::array::uniform3(-1.0f64..1.0),
        motion in prop::collection::vec(prop::array::uniform3(-0.8f64..0.8), 5),
        per_wheel in any::<bool>(),
        least_peak in any::<bool>(),
    ) {
        let mode = if per_wheel { ControlMode::PerWheel } else { ControlMode::Decoupled };
        let allocation = if least_peak { AllocationMode::LeastPeak } else { AllocationMode::LeastEnergy };
        let (mut a, mut b) = (controller::<f32>(mode, allocation), controller::<f64>(mode, allocation));
        let layout = small_size_robot::<f64>().unwrap().layout().clone();
        let supply = a.config().motors[0].supply_voltage;
        let limit = a.config().traction_limits.max();
        for k in 0..100 {
            let m = motion[k / 20];
            let speeds = layout.wheel_speeds(&Twist::new(m[0], m[1], 2.0 * m[2]));
            let cmd = (k % 10 == 0).then(|| Command::body(Twist::new(command[0], command[1], 2.0 * command[2])));
            let out64 = b.step(cmd, &Measurements { wheel_speeds: speeds, gyro_rate: None }, 0.001);
            let speeds32: SVector<f32, 4> = speeds.map(|x| x as f32);
            let cmd32 = cmd.map(|c| Command::body(Twist::new(c.twist.vx as f32, c.twist.vy as f32, c.twist.omega as f32)));
            let out32 = a.step(cmd32, &Measurements { wheel_speeds: speeds32, gyro_rate: None }, 0.001);
            prop_assert_eq!(out32.brake, out64.brake);
            for w in 0..4 {
                let dv = (f64::from(out32.voltages[w]) - out64.voltages[w]).abs();
                prop_assert!(dv <= 5e-4 * f64::from(supply), "tick {}, wheel {}: {} V vs {} V", k, w, out32.voltages[w], out64.voltages[w]);
                let df = (f64::from(out32.forces[w]) - out64.forces[w]).abs();
                prop_assert!(df <= 1e-3 * f64::from(limit), "tick {}, wheel {}: {} N vs {} N", k, w, out32.forces[w], out64.forces[w]);
            }
        }
    }
}
