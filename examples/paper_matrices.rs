//! Prints the paper's matrices for the default robot (the symmetric four-wheel robot at
//! `phi = 30` degrees, `R = 0.08 m`, 2.5 kg, `alpha = 0.5`), in our frame and units, with
//! what it can do: effective motors, roller share and top speed by direction.
//!
//! Run: `cargo run --release --example paper_matrices`

use omni::nalgebra::{SMatrix, Vector4};
use omni::traction::traction_limits;
use omni::{Acceleration, AllocationMode, Allocator, Layout, Robot, Twist};

fn show<const R: usize, const C: usize>(title: &str, m: &SMatrix<f64, R, C>) {
    println!("{title}");
    for row in m.row_iter() {
        let cells: Vec<String> =
            row.iter().map(|x| format!("{:>9.4}", if x.abs() < 5e-13 { 0.0 } else { *x })).collect();
        println!("  [{} ]", cells.join(""));
    }
}

fn main() -> Result<(), omni::Error> {
    let phi = 30f64.to_radians();
    let layout = Layout::<f64, 4>::symmetric4(phi, 0.08)?;
    let robot = Robot::with_alpha(layout.clone(), 2.5, 0.5)?;
    println!("Symmetric four-wheel robot: phi = 30 deg, R = 0.08 m, m = 2.5 kg, alpha = 0.5");
    println!("frame: x forward, y left; twist (vx, vy, omega) in m/s, m/s, rad/s;");
    println!("wheels 1 front-right, 2 front-left, 3 rear-left, 4 rear-right (the paper's order)\n");
    show("D (wheel speeds = D twist):", layout.velocity_coupling());
    show("D+ (closed form, twist = D+ wheel speeds):", layout.velocity_coupling_pinv());
    show("D D+:", &(layout.velocity_coupling() * layout.velocity_coupling_pinv()));
    show("P = I - D D+ (slip residual = P m):", &layout.projector());
    show("C = M^-1 D^T (accelerations = C forces):", robot.force_coupling());
    show("C+ (least-energy forces = C+ acceleration):", robot.force_coupling_pinv());
    show("D C (wheel-speed increment per N.s):", &(layout.velocity_coupling() * robot.force_coupling()));
    if let Some(k) = layout.kernel_vector(0) {
        println!("kernel of C (forces that move nothing): {:.4?}", k.as_slice());
    }

    let forward = layout.wheel_speeds(&Twist::new(1.0, 0.0, 0.0));
    println!("\nforward at 1 m/s -> wheel speeds {:.4?} m/s", forward.as_slice());
    let slipping = forward + Vector4::new(0.2, 0.0, 0.0, 0.0);
    println!(
        "wheel 1 slipping by 0.2 m/s: residual {:.4?}, corrected {:.4?}",
        layout.slip_residual(&slipping).as_slice(),
        layout.make_consistent(&slipping).as_slice()
    );
    let f = robot.forces(&Acceleration::new(1.0, 0.0, 0.0));
    println!("least-energy forces for 1 m/s^2 forward: {:.4?} N", f.as_slice());

    println!("\nheading  effective motors  roller share  top speed at 3 m/s wheel limit");
    for deg in [0.0f64, 45.0, 90.0, 135.0, 180.0] {
        let h = deg.to_radians();
        println!(
            "{deg:>5.0} deg {:>12.3} {:>14.1} % {:>12.3} m/s",
            layout.effective_motors(h)?,
            100.0 * layout.roller_share(h)?,
            layout.top_speed(h, 3.0)?
        );
    }

    // Traction limit (Section 7): mu N_i per wheel, 0.8 * 2.5 kg * g / 4 = 4.9 N.
    let limits = traction_limits(&layout, 2.5, 0.04, 0.8, &Acceleration::zero())?;
    let alloc = Allocator::new(&robot);
    println!("\nlargest acceleration before a wheel slips (mu = 0.8), while turning at 20 rad/s^2:");
    println!("heading  least energy  least peak");
    for deg in [0.0f64, 30.0, 60.0, 90.0] {
        let h = deg.to_radians();
        let wanted = Acceleration::new(100.0 * h.cos(), 100.0 * h.sin(), 2000.0);
        let at = |mode| 100.0 * alloc.allocate(&wanted, &limits, mode).scale;
        println!(
            "{deg:>5.0} deg {:>9.2} m/s^2 {:>8.2} m/s^2",
            at(AllocationMode::LeastEnergy),
            at(AllocationMode::LeastPeak)
        );
    }
    Ok(())
}
