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

/// The robot tips when its zero-moment point leaves the wheels' polygon: with the centre of
/// mass 12 cm high and the front wheels 4 cm ahead of the centre, above g 0.04 / 0.12 = 3.3
/// m/s^2 forward; the summary says when and which wheel lifted, the run stops there, and the
/// log holds every wheel's load.
#[test]
fn tip_over_is_reported() {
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
    assert!(m.tipped, "{m:?}");
    let t = m.tipped_at_s.unwrap();
    assert!(t < 0.2 && m.duration_s < 0.25, "tipped at {t} s, the run ended at {} s", m.duration_s);
    assert!(matches!(m.tipped_wheel, Some(0 | 1)), "a front wheel lifts: {:?}", m.tipped_wheel);
    for k in 0..4 {
        assert!(r.log.column(&format!("load_{k}")).is_some());
    }
    // At that moment the acceleration had passed the tipping limit.
    let (time, vx) = (r.log.column("t").unwrap(), r.log.column("vx").unwrap());
    let n = time.len();
    let a = vx[n - 1] / time[n - 1];
    assert!(a > 9.80665 * 0.04 / 0.12 * 0.9, "acceleration {a} m/s^2 when it tipped");
    // The same robot at the default height does not tip.
    s.robot.com_height = 0.04;
    let r = run(&s, &mut |_| {}).unwrap();
    assert!(!r.summary.tipped && r.summary.wheel_lift_at_s.is_none(), "{:?}", r.summary);
}
