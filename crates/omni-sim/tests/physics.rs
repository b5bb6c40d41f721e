//! The plant's physics against its own conservation laws and against closed forms: the power
//! balance of every step (omni, mecanum, motors alone, braking, at the current limit, at and
//! beyond the friction limit), the joint friction cone, wheels spun in the kernel pattern,
//! tip-over.

use nalgebra::SVector;
use omni_sim::experiments::default_params;
use omni_sim::plant::{Energy, Input, Params, Plant, WheelFaults};
use omni_sim::scenario::{LayoutSpec, SegmentSpec};
use omni_sim::{Scenario, run};

fn params(layout: Option<LayoutSpec>) -> Params<4> {
    let mut s = Scenario::default();
    if let Some(l) = layout {
        s.robot.layout = l;
    }
    omni_sim::model::build::<4>(&s).unwrap().plant
}

/// The three balances of `Energy` over one run of `steps` steps of `input`, checked after
/// every step: (mechanical, electrical, motors) error relative to the energies involved.
fn balances(plant: &mut Plant<4>, input: impl Fn(usize, &Plant<4>) -> Input<4>, faults: WheelFaults<4>, steps: usize) {
    let h = omni_sim::scenario::DEFAULT_STEP;
    let k0 = plant.kinetic_energy();
    let l0 = plant.inductive_energy();
    let e0 = plant.energy;
    for k in 0..steps {
        let i = input(k, plant);
        plant.step(&i, &faults, h);
        let e = since(&plant.energy, &e0);
        let scale = 1e-3 + e.shaft_work.abs() + e.contact + e.motor_friction + e.rollers + e.battery.abs() + e.copper;
        let mechanical = plant.kinetic_energy() - k0 - (e.shaft_work - e.motor_friction - e.contact - e.rollers);
        let electrical = e.battery - (e.battery_loss + e.copper + e.inductive + e.conversion + e.disconnect);
        let motors = e.conversion + e.constant_mismatch - (e.shaft_work + e.gearbox);
        let stored = plant.inductive_energy() - l0 - e.inductive;
        for (name, err) in
            [("mechanical", mechanical), ("electrical", electrical), ("motors", motors), ("inductance", stored)]
        {
            assert!(err.abs() <= 1e-9 * scale, "step {k}: {name} balance off by {err:e} J (scale {scale:e} J)\n{e:?}");
        }
        // Dissipation is dissipation: it never runs backwards over a run.
        assert!(e.contact >= -1e-12 && e.rollers >= -1e-12 && e.copper >= 0.0 && e.gearbox >= -1e-9, "{e:?}");
    }
}

/// The energies of `now` since `then`.
fn since(now: &Energy, then: &Energy) -> Energy {
    Energy {
        battery: now.battery - then.battery,
        battery_loss: now.battery_loss - then.battery_loss,
        copper: now.copper - then.copper,
        inductive: now.inductive - then.inductive,
        conversion: now.conversion - then.conversion,
        constant_mismatch: now.constant_mismatch - then.constant_mismatch,
        disconnect: now.disconnect - then.disconnect,
        shaft_work: now.shaft_work - then.shaft_work,
        gearbox: now.gearbox - then.gearbox,
        motor_friction: now.motor_friction - then.motor_friction,
        contact: now.contact - then.contact,
        rollers: now.rollers - then.rollers,
    }
}

fn duty(d: [f64; 4]) -> Input<4> {
    Input::Duty(SVector::from(d))
}

#[test]
fn power_balance_omni_at_and_beyond_the_friction_limit() {
    // Full duty from rest: the wheels spin up far beyond what traction passes (slip).
    let mut plant = Plant::new(default_params().unwrap());
    let slip = std::cell::Cell::new(0.0f64);
    let input = |_: usize, p: &Plant<4>| {
        slip.set(slip.get().max(p.contacts.slip.amax()));
        duty([1.0, -1.0, -1.0, 1.0])
    };
    balances(&mut plant, input, WheelFaults::default(), 1500);
    assert!(slip.get() > 0.1, "the wheels slip ({} m/s)", slip.get());
    assert!(plant.energy.contact > 1.0, "sliding dissipates: {} J", plant.energy.contact);
    // Gentle driving, then braking by shorting the motors (duty 0), then reversing.
    let mut plant = Plant::new(default_params().unwrap());
    balances(
        &mut plant,
        |k, _| match k {
            0..400 => duty([0.3, -0.3, -0.3, 0.3]),
            400..800 => duty([0.0; 4]),
            _ => duty([-0.5, 0.2, 0.6, -0.1]),
        },
        WheelFaults::default(),
        1200,
    );
}

#[test]
fn power_balance_mecanum_with_spinning_rollers() {
    let mut plant = Plant::new(params(Some(LayoutSpec::Mecanum { half_length: 0.12, half_width: 0.1 })));
    // Strafing and turning: every roller spins; then beyond the friction limit.
    balances(
        &mut plant,
        |k, _| if k < 800 { duty([-0.4, 0.4, 0.4, -0.4]) } else { duty([1.0, 1.0, -1.0, 0.2]) },
        WheelFaults::default(),
        1600,
    );
    assert!(plant.roller_speed.amax() > 0.1, "rollers spin: {}", plant.roller_speed);
    assert!(plant.energy.rollers > 0.0);
}

#[test]
fn power_balance_motors_alone_braking_and_current_limit() {
    // Lifted wheels: motors and wheel inertia only. Full duty reaches the current limit.
    let mut plant = Plant::new(default_params().unwrap());
    let lifted = WheelFaults { motor_failed: [false; 4], lifted: [true; 4] };
    balances(&mut plant, |k, _| if k < 300 { duty([1.0, -1.0, 0.5, 0.0]) } else { duty([0.0; 4]) }, lifted, 900);
    // Braking in generator mode: the winding's heat comes from the wheel's energy, less the
    // gearbox's loss (efficiency applies in that direction too: the motor gets eta of it).
    let mut p = default_params().unwrap();
    p.battery.resistance = 0.0;
    let mut plant = Plant::new(p);
    plant.wheel_speed = SVector::from([200.0, 0.0, 0.0, 0.0]);
    let k0 = plant.kinetic_energy();
    let faults = WheelFaults { motor_failed: [false; 4], lifted: [true; 4] };
    for _ in 0..400 {
        plant.step(&duty([0.0; 4]), &faults, 1e-3);
    }
    let e = plant.energy;
    let lost = k0 - plant.kinetic_energy();
    assert!(e.shaft_work < 0.0 && e.copper > 0.0);
    assert!(e.copper < lost, "heat {} J from {} J of kinetic energy", e.copper, lost);
    let eta = plant.params.drives[0].efficiency;
    let rotor = e.conversion + e.constant_mismatch;
    assert!((rotor / e.shaft_work - eta).abs() < 1e-6, "braking: rotor {rotor} J of shaft {} J", e.shaft_work);
}

#[test]
fn a_failed_motor_loses_its_inductive_energy_once() {
    let mut plant = Plant::new(default_params().unwrap());
    let mut failed = WheelFaults::<4>::default();
    balances(&mut plant, |_, _| duty([0.5; 4]), failed, 50);
    failed.motor_failed[1] = true;
    balances(&mut plant, |_, _| duty([0.5; 4]), failed, 50);
    assert!(plant.energy.disconnect > 0.0 && plant.current[1] == 0.0);
}

/// One friction cone per contact: drive and roller forces together stay within mu N.
#[test]
fn one_friction_cone_per_contact() {
    let mut plant = Plant::new(params(Some(LayoutSpec::Mecanum { half_length: 0.12, half_width: 0.1 })));
    let mu = plant.params.floor.mu;
    let mut worst: f64 = 0.0;
    for k in 0..1000 {
        let d = if k < 500 { [1.0, -1.0, 1.0, -1.0] } else { [1.0, 1.0, 1.0, 1.0] };
        plant.step(&duty(d), &WheelFaults::default(), 1e-3);
        let c = &plant.contacts;
        for w in 0..4 {
            worst = worst.max(c.magnitude[w] / (mu * c.loads[w]));
        }
    }
    assert!(worst <= 1.0 + 1e-9 && worst > 0.99, "largest |F| / (mu N) = {worst}");
}

/// Wheels spun in the kernel pattern of the symmetric robot, `(1,-1,1,-1)`, are a slip that
/// no rigid motion makes: the contacts' friction brakes it to zero while the body stays put.
#[test]
fn slip_in_the_kernel_pattern_decays() {
    let mut plant = Plant::new(default_params().unwrap());
    let pattern = SVector::<f64, 4>::new(1.0, -1.0, 1.0, -1.0) * 0.5;
    plant.wheel_speed = pattern * 40.0; // 20 rad/s, 0.5 m/s at the rim
    let failed = WheelFaults { motor_failed: [true; 4], lifted: [false; 4] };
    let kernel = |p: &Plant<4>| p.rim_speeds().dot(&pattern) / pattern.norm();
    let start = kernel(&plant);
    let mut largest_speed: f64 = 0.0;
    for _ in 0..300 {
        plant.step(&Input::Duty(SVector::zeros()), &failed, 1e-3);
        largest_speed = largest_speed.max(plant.velocity.norm()).max(plant.omega.abs() * 0.08);
    }
    let end = kernel(&plant);
    assert!(end.abs() < 1e-3 * start.abs(), "kernel component {start} -> {end} m/s");
    assert!(largest_speed < 1e-6, "the body moved: {largest_speed} m/s");
}

/// Accelerating harder than its front wheels' load allows does not end the run (it used to
/// stop there, called "tipped"): with the centre of mass 12 cm high and the rear wheels 4 cm
/// behind the centre, above g 0.04 / 0.12 = 3.3 m/s^2 forward the front wheels' load reaches
/// zero; with their drive gone the robot accelerates less, so it never pitches onto its rear
/// edge, finishes its 1 s run at 2 m/s, and its front wheels carry their share again at
/// cruise.
#[test]
fn a_robot_that_lifts_its_front_wheels_keeps_running() {
    let mut s = Scenario::default();
    s.robot.com_height = 0.12;
    s.controller.max_acceleration = 6.0;
    s.controller.mu = 1.2;
    s.floor.mu = 1.2;
    s.command.segments =
        vec![SegmentSpec { duration: 1.0, vx: 2.0, vy: 0.0, omega: 0.0, frame: omni_core::Frame::Body }];
    s.sim.duration = 1.0;
    let r = run(&s, &mut |_| {}).unwrap();
    let m = &r.summary;
    let t = m.wheel_lift_at_s.expect("a wheel's load reached zero");
    assert!(t < 0.2, "lifted at {t} s");
    assert!(matches!(m.wheel_lift_wheel, Some(0 | 1)), "a front wheel lifts: {:?}", m.wheel_lift_wheel);
    assert!(!m.tipped && m.duration_s > 0.999, "it runs to the end: {m:?}");
    assert!(m.max_pitch_deg < 1.0, "it does not pitch: {} deg", m.max_pitch_deg);
    let vx = r.log.column("vx").unwrap();
    assert!(*vx.last().unwrap() > 1.95, "it reaches its speed: {:?}", vx.last());
    let load0 = r.log.column("load_0").unwrap();
    assert!(*load0.last().unwrap() > 5.0, "front load at the end {:?}", load0.last());
    // The same robot at the default height keeps every wheel down.
    s.robot.com_height = 0.04;
    let r = run(&s, &mut |_| {}).unwrap();
    assert!(r.summary.pitch_at_s.is_none() && r.summary.wheel_lift_at_s.is_none(), "{:?}", r.summary);
}

/// A wheel lifted by a fault takes its grip away, it does not tilt the chassis: the
/// four-wheel robot does not tip towards it (on the three wheels left, the polygon's
/// diagonal passes through the centre; the run used to stop at once, "tipped").
#[test]
fn a_wheel_lifted_by_a_fault_does_not_tip_the_robot() {
    let mut s = Scenario::default();
    s.command.segments =
        vec![SegmentSpec { duration: 2.0, vx: 0.5, vy: 0.5, omega: 0.0, frame: omni_core::Frame::Body }];
    s.sim.duration = 2.0;
    s.faults = vec![omni_sim::scenario::FaultSpec {
        kind: omni_sim::scenario::FaultKind::LiftedWheel,
        wheel: 1,
        start: 0.5,
        end: Some(0.6),
        ticks: 0,
        announce_after: None,
    }];
    let r = run(&s, &mut |_| {}).unwrap();
    let m = &r.summary;
    assert!(!m.tipped && m.duration_s > 1.999 && m.pitch_at_s.is_none(), "{m:?}");
}

/// A robot tips over when, pitched on its edge, its centre of mass passes over that edge.
/// With the centre of mass 20 cm high it pitches onto its rear edge (rear wheels 4 cm behind
/// the centre), the angle grows without landing in between, and the run stops at the angle
/// of the layout's geometry, atan(0.04 / 0.2) = 11.31 deg (that angle is the plant's own
/// stopping rule: what this checks independently is the edge, the lever from the layout and
/// that the pitch grows steadily rather than hopping).
#[test]
fn a_top_heavy_robot_tips_over_its_rear_edge() {
    let mut s = Scenario::default();
    s.robot.com_height = 0.2;
    s.controller.max_acceleration = 8.0;
    s.controller.mu = 1.2;
    s.floor.mu = 1.2;
    s.command.segments =
        vec![SegmentSpec { duration: 1.0, vx: 3.0, vy: 0.0, omega: 0.0, frame: omni_core::Frame::Body }];
    s.sim.duration = 1.0;
    let r = run(&s, &mut |_| {}).unwrap();
    let m = &r.summary;
    let layout = omni_sim::model::build_layout::<4>(&s.robot.layout).unwrap();
    let rear = layout.wheels()[m.tipped_wheel.expect("it tipped over")].position;
    assert!(rear.x < 0.0, "it tips backwards, over a rear wheel: {rear:?}");
    let angle = (-rear.x).atan2(0.2).to_degrees();
    let t = m.tipped_at_s.unwrap();
    assert!(m.pitch_at_s.unwrap() < t && (m.duration_s - t).abs() < 2e-3, "{m:?}");
    assert!((m.max_pitch_deg - angle).abs() < 0.2, "tipped at {} deg, the geometry's {angle} deg", m.max_pitch_deg);
    let (time, pitch) = (r.log.column("t").unwrap(), r.log.column("pitch").unwrap());
    let start = time.iter().position(|x| *x >= m.pitch_at_s.unwrap() + 0.01).unwrap();
    assert!(pitch[start..].windows(2).all(|w| w[1] >= w[0] && w[1] > 0.0), "the pitch hopped");
}

/// Gearbox loss is Coulomb friction in the gear mesh: set-valued at rest, where a wheel whose
/// motor gives the torque `T` (at the wheel) can pass any torque between `eta T` (the motor
/// about to drive it) and `T / eta` (the wheel about to drive the motor). The symmetric robot
/// with voltages `V (1, -1, 1, -a)`, `a = 0.85`: wheels 0 to 2 creep forward through their
/// tyres and push with the voltage-step closed form at zero speed, `f = eta G k_t V / (R r)`
/// (DESIGN.md's `V = R f r / (G k_t eta) + k_e G s / r` at `s = 0`, less the back-EMF of the
/// creep); the body stays put only while the forces stay in the kernel `(1, -1, 1, -1)`, so
/// wheel 3 must hold `f` although its motor gives only `a T`. Its gear holds it
/// (`f r / (a T) = eta / a = 1.059`, inside `[1, 1/eta]`): the wheel stays still and its rim
/// force is steady. (Before the gearbox was part of the implicit friction the plant chose
/// `eta` or `1/eta` from the sign of the speed at the step's start: wheel 3 dithered about
/// zero, its force changed by up to 3.9 % from one step to the next and the four forces
/// differed by 20 %.)
#[test]
fn a_wheel_held_by_its_gear_keeps_a_steady_rim_force() {
    let mut p = default_params().unwrap();
    for d in &mut p.drives {
        d.viscous_friction = 0.0;
        d.coulomb_friction = 0.0;
    }
    p.floor.roller_viscous = 0.0;
    p.floor.roller_coulomb = 0.0;
    p.com_height = 0.0;
    // A stiff tyre: wheel 3 stays still only while its contact point moves with the tyre's
    // creep, so the body drifts at about that speed, which changes the others' back-EMF.
    p.floor.slip_speed = 1e-5;
    let d = p.drives[0].clone();
    let (g, kt, ke, eta, res, r) =
        (d.gear_ratio, d.torque_constant, d.back_emf_constant, d.efficiency, d.resistance, d.wheel_radius);
    let (volts, a) = (0.5, 0.85);
    // Closed form of the pushing wheels: the tyre's regularised Coulomb law at the creep u,
    // L u / sqrt(u^2 + eps^2) with L = mu m g / 4, equals the motor's torque through the
    // gear, eta G k_t (V - k_e G u / r) / R, over r (bisection on u).
    let limit = p.floor.mu * p.mass * omni_core::traction::GRAVITY / 4.0;
    let eps = p.floor.slip_speed;
    let excess = |u: f64| limit * u / (u * u + eps * eps).sqrt() - eta * g * kt * (volts - ke * g * u / r) / (res * r);
    let (mut lo, mut hi) = (0.0, 10.0 * eps);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if excess(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    let creep = 0.5 * (lo + hi);
    let f = eta * g * kt * (volts - ke * g * creep / r) / (res * r);
    let design = eta * g * kt * volts / (res * r);
    assert!((f / design - 1.0).abs() < 1e-4, "the creep's back-EMF: {f} N of {design} N");
    let torque = g * kt * volts / res; // T, N m at the wheel, of wheels 0 to 2 at stall
    assert!(f * r / (a * torque) > 1.0 && f * r / (a * torque) < 1.0 / eta, "wheel 3's gear can hold it");

    let mut plant = Plant::new(p);
    let input = Input::Voltages(SVector::from([volts, -volts, volts, -a * volts]));
    // The regularised gear passes q(w) = eta + (1 - eta) e / (|w| + e) of the motor's torque
    // at the wheel speed w, e = GEAR_SLIP_SHARE slip_speed / r (the plant's documented law).
    let e = omni_sim::plant::GEAR_SLIP_SHARE * eps / r;
    let at_speed = |w: f64| (eta + (1.0 - eta) * e / (w.abs() + e)) * g * kt * (volts - ke * g * w.abs()) / (res * r);
    let (mut jump, mut physical, mut law, mut spread, mut held, mut body) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut previous = 0.0;
    for k in 0..1000 {
        plant.step(&input, &WheelFaults::default(), 1e-3);
        let forces = plant.contacts.forces;
        if k >= 500 {
            jump = jump.max((forces[3] / previous - 1.0).abs());
            for w in 0..3 {
                physical = physical.max((forces[w].abs() / f - 1.0).abs());
                law = law.max((forces[w].abs() / at_speed(plant.wheel_speed[w]) - 1.0).abs());
            }
            let (lo, hi) = (forces.abs().min(), forces.abs().max());
            spread = spread.max(hi / lo - 1.0);
            held = held.max(plant.wheel_speed[3].abs());
            body = body.max(plant.velocity.norm()).max(plant.omega.abs() * 0.08);
        }
        previous = forces[3];
    }
    eprintln!(
        "held wheel: rim forces {:?} N, wheel speeds {:?} rad/s; over the last 0.5 s: wheel 3's force changes by \
         {jump:.1e} per step, the four differ by {spread:.1e}; the pushing wheels are {law:.1e} off the law at their \
         speed, {physical:.1e} off the closed form {f:.4} N (creep {creep:.2e} m/s); body {body:.1e} m/s",
        plant.contacts.forces.as_slice(),
        plant.wheel_speed.as_slice()
    );
    assert!(jump < 1e-9, "wheel 3's rim force changes by {jump} from one step to the next");
    assert!(spread < 1e-6, "wheel 3 holds what the others push: the forces differ by {spread}");
    assert!(law < 1e-6, "the pushing wheels' forces are {law} off q(w) G k_t (V - k_e G w) / (R r)");
    // The regularisation's share at the pushing wheels' speed (about 2.9e-4 rad/s): 1.5e-3.
    assert!(physical < 2e-3, "rim forces {physical} off the closed form {f} N");
    assert!(held < 1e-4, "wheel 3 held: {held} rad/s");
    assert!(body < 1e-5, "the body stays put, up to the tyres' creep: {body} m/s");
}

/// The review's probe of the gearbox near stall: the default robot from rest under 100 random
/// constant voltages (up to 2 V per motor, 0.5 s each). A wheel whose speed passes through
/// zero changes its rim force once, in one direction (the gear's power reverses: it passes
/// `eta T` one way and `T / eta` the other); a wheel the others hold near zero keeps a steady
/// force. What must not happen is a flip: near stall (`|omega| < 0.03` rad/s, `|f| > 0.5` N)
/// a change of more than 5 % from one step to the next followed by one of more than 5 % back.
/// (The plant that chose `eta` or `1/eta` from the sign of the speed at the step's start
/// flipped 822 times in these runs, by up to 16 %.)
#[test]
fn near_stall_rim_forces_do_not_flip() {
    let p = default_params().unwrap();
    let mut seed = 12345u64;
    let mut uniform = || {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (mut flips, mut near_stall, mut largest) = (0usize, 0usize, 0.0f64);
    for _ in 0..100 {
        let volts = SVector::<f64, 4>::from_fn(|_, _| 2.0 * uniform());
        let mut plant = Plant::new(p.clone());
        let mut force = [0.0f64; 4];
        let mut change = [0.0f64; 4];
        for step in 0..500 {
            let w0 = plant.wheel_speed;
            plant.step(&Input::Voltages(volts), &WheelFaults::default(), 1e-3);
            for k in 0..4 {
                let (f, w) = (plant.contacts.forces[k], plant.wheel_speed[k]);
                let now = f / force[k] - 1.0;
                if step > 20 && w.abs() < 0.03 && w0[k].abs() < 0.03 && f.abs() > 0.5 {
                    near_stall += 1;
                    if now.abs() > 0.05 && change[k].abs() > 0.05 && now * change[k] < 0.0 {
                        flips += 1;
                        largest = largest.max(now.abs());
                    }
                }
                (force[k], change[k]) = (f, now);
            }
        }
    }
    eprintln!("near stall: {near_stall} wheel steps, {flips} flips (largest {largest:.3})");
    assert!(near_stall > 1000, "the probe reaches stall: {near_stall} wheel steps");
    assert_eq!(flips, 0, "rim forces flip near stall (largest {largest})");
}
