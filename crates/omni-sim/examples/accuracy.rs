//! The plant's integration error against a fine-step reference, open loop (duty cycles held
//! for 1 ms like a controller's output): `cargo run --release -p omni-sim --example accuracy`.

use nalgebra::SVector;
use omni_sim::plant::{Input, Plant, WheelFaults};

fn main() -> Result<(), omni_sim::SimError> {
    let params = omni_sim::experiments::default_params()?;
    let torques = std::env::var_os("TORQUES").is_some();
    let simulate = |h: f64| {
        let mut plant = Plant::new(params.clone());
        let tick = 1e-3;
        for k in 0..1000 {
            let t = k as f64 * tick;
            let duty = SVector::<f64, 4>::from_fn(|i, _| 0.25 * (6.0 * t + i as f64 * 1.3).sin() + 0.1);
            let n = (tick / h).round() as usize;
            for _ in 0..n {
                let input = if torques { Input::Torques(duty * 0.05) } else { Input::Duty(duty) };
                plant.step(&input, &WheelFaults::default(), tick / n as f64);
            }
        }
        plant
    };
    let reference = simulate(1e-6);
    for h in [1e-3, 5e-4, 2.5e-4, 1e-4] {
        let p = simulate(h);
        println!(
            "h = {h:e}: position error {:.2e} m, heading {:.2e} rad, velocity {:.2e} m/s, wheel speed {:.2e} rad/s",
            (p.position - reference.position).norm(),
            (p.heading - reference.heading).abs(),
            (p.velocity - reference.velocity).norm(),
            (p.wheel_speed - reference.wheel_speed).amax()
        );
    }
    Ok(())
}
