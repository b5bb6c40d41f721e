//! The controller built from an arbitrary configuration (the preset with arbitrary values
//! in any of its fields) and stepped over many ticks with arbitrary commands, measurements
//! and `dt`. Properties: never a panic; every output finite, the voltages within each
//! motor's supply and the duty within [-1, 1]; the safe output (brake, zero voltages) with a
//! fault flag whenever a sample was invalid.
#![no_main]

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use omni_core::nalgebra::{SVector, Vector2};
use omni_core::presets::{small_size_controller, small_size_robot};
use omni_core::{
    AllocationMode, Command, ControlMode, Controller, ControllerConfig, Faults, Frame, Measurements, Twist,
};

#[derive(Arbitrary, Debug)]
struct Tick {
    command: Option<([f32; 3], bool, [f32; 2])>,
    wheel_speeds: [f32; 4],
    gyro: Option<f32>,
    dt: f32,
    healthy: Option<[bool; 4]>,
}

#[derive(Arbitrary, Debug)]
struct Input {
    edits: Vec<(u8, u8, f32)>,
    ticks: Vec<Tick>,
}

/// Sets field `which` (of 24) of the configuration, for wheel `k % 4` where it is per wheel.
fn edit(c: &mut ControllerConfig<f32, 4>, which: u8, k: u8, v: f32) {
    let k = usize::from(k % 4);
    match which % 24 {
        0 => c.translation.kp = v,
        1 => c.translation.ki = v,
        2 => c.translation.kd = v,
        3 => c.translation.output_limit = v,
        4 => c.rotation.kp = v,
        5 => c.rotation.derivative_filter = v,
        6 => c.limits.max_acceleration = v,
        7 => c.limits.max_angular_acceleration = v,
        8 => c.limits.max_jerk = Some(v),
        9 => c.limits.max_wheel_speed = v,
        10 => c.traction_limits[k] = v,
        11 => c.motors[k].efficiency = v,
        12 => c.motors[k].supply_voltage = v,
        13 => c.motors[k].current_limit = v,
        14 => c.motors[k].resistance = v,
        15 => c.slip.threshold = v,
        16 => c.slip.traction_derate = v,
        17 => c.command_timeout = v,
        18 => c.gyro_weight = v,
        19 => c.plausibility.max_dt = v,
        20 => c.allocation = if v > 0.0 { AllocationMode::LeastPeak } else { AllocationMode::LeastEnergy },
        21 => c.mode = if v > 0.0 { ControlMode::PerWheel } else { ControlMode::Decoupled },
        22 => c.translation_every = v as u16,
        _ => c.motors[k].inverted = v > 0.0,
    }
}

fuzz_target!(|input: Input| {
    let Ok(robot) = small_size_robot::<f32>() else { return };
    let Ok(mut config) = small_size_controller(&robot) else { return };
    for &(which, k, v) in input.edits.iter().take(8) {
        edit(&mut config, which, k, v);
    }
    let Ok(mut controller) = Controller::new(robot, config) else { return };
    for tick in input.ticks.iter().take(200) {
        if let Some(h) = tick.healthy {
            let _ = controller.set_healthy(h);
        }
        let command = tick.command.map(|(t, field, centre)| Command {
            twist: Twist::new(t[0], t[1], t[2]),
            frame: if field { Frame::Field } else { Frame::Body },
            center_of_rotation: Vector2::new(centre[0], centre[1]),
        });
        let m = Measurements { wheel_speeds: SVector::from(tick.wheel_speeds), gyro_rate: tick.gyro };
        let out = controller.step(command, &m, tick.dt);
        for k in 0..4 {
            let supply = config.motors[k].supply_voltage;
            assert!(out.voltages[k].is_finite() && out.voltages[k].abs() <= supply * 1.0001, "{out:?}");
            assert!(out.duty[k].is_finite() && out.duty[k].abs() <= 1.0001, "{out:?}");
            assert!(out.forces[k].is_finite(), "{out:?}");
        }
        let invalid = !tick.dt.is_finite()
            || tick.dt <= 0.0
            || tick.wheel_speeds.iter().any(|x| !x.is_finite())
            || tick.gyro.is_some_and(|g| !g.is_finite());
        if invalid {
            assert!(out.brake && out.status.faults.contains(Faults::INVALID_SAMPLE), "{tick:?} -> {out:?}");
        }
        if out.brake {
            assert!(out.voltages.iter().all(|v| *v == 0.0), "{out:?}");
        }
    }
});
