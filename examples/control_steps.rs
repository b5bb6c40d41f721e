//! Runs `STEPS` control steps of the default robot (f32, decoupled, least energy) and a
//! baseline of as many kinematics calls, for instruction counting under callgrind:
//! `scripts/count-instructions` (see docs/PERFORMANCE.md).

use std::hint::black_box;

use omni::presets::{small_size_controller, small_size_robot};
use omni::{Command, Controller, Measurements, Twist};

fn main() -> Result<(), omni::Error> {
    let steps: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let robot = small_size_robot::<f32>()?;
    let mut cfg = small_size_controller(&robot)?;
    cfg.command_timeout = 1e9;
    let mut ctl = Controller::new(robot.clone(), cfg)?;
    let m = Measurements { wheel_speeds: robot.layout().wheel_speeds(&Twist::new(0.8, 0.3, 1.0)), gyro_rate: None };
    let _first = ctl.step(Some(Command::body(Twist::new(1.0, 0.5, 2.0))), &m, 0.001);
    for _ in 0..steps {
        black_box(ctl.step(None, black_box(&m), 0.001));
    }
    Ok(())
}
