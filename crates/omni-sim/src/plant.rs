//! The plant: a planar rigid body on N Swedish wheels, each driven by a brushed DC motor
//! through a gearbox, with regularised Coulomb traction, roller friction, load transfer,
//! wheel lift and integer encoders.
//!
//! Integration (fixed step `h`, deterministic): the motor current is advanced by the exact
//! solution of `L di/dt = V - R i - e` over the step (so the electrical time constant
//! `L/R`, a third of a millisecond, never limits the step); velocities then positions by
//! semi-implicit Euler. Positions and velocities live in the world frame, so a body
//! without forces moves exactly in a straight line at constant speed.

use nalgebra::{SVector, Vector2};
use omni_core::traction::normal_loads_with;
use omni_core::{Acceleration, Layout, Twist};

use crate::scenario::{FloorSpec, MotorSpec, PatchSpec};

/// Regularisation speed of the motors' Coulomb friction, rad/s at the motor.
const MOTOR_FRICTION_SPEED: f64 = 1.0;

/// The fixed physical parameters.
#[derive(Clone, Debug)]
pub struct Params<const N: usize> {
    /// Wheel layout.
    pub layout: Layout<f64, N>,
    /// Mass, kg.
    pub mass: f64,
    /// Moment of inertia, kg m^2.
    pub inertia: f64,
    /// Centre of mass height, m.
    pub com_height: f64,
    /// Wheel radius, m.
    pub wheel_radius: f64,
    /// Wheel plus rotor inertia seen at the wheel (`J_w + G^2 J_rotor`), kg m^2.
    pub wheel_inertia: f64,
    /// The motor.
    pub motor: MotorSpec,
    /// The floor.
    pub floor: FloorSpec,
}

impl<const N: usize> Params<N> {
    /// Back-EMF constant, V s/rad.
    pub fn back_emf_constant(&self) -> f64 {
        60.0 / (self.motor.speed_constant_rpm_per_v * std::f64::consts::TAU)
    }
}

/// What drives the wheels during a step.
#[derive(Clone, Copy, Debug)]
pub enum Drive<const N: usize> {
    /// Terminal voltages, V (our sign convention), clamped to the supply.
    Voltages(SVector<f64, N>),
    /// Torques at the wheel axles, N m, bypassing the motors (for validation).
    Torques(SVector<f64, N>),
}

/// Per-wheel fault state the plant obeys.
#[derive(Clone, Copy, Debug)]
pub struct WheelFaults<const N: usize> {
    /// The motor gives no torque (open circuit); the wheel still rolls.
    pub motor_failed: [bool; N],
    /// The wheel is off the floor.
    pub lifted: [bool; N],
}

/// What happened at the contacts during the last step.
#[derive(Clone, Copy, Debug)]
pub struct Contacts<const N: usize> {
    /// Rim force of each wheel (N, along `d_i`; the floor pushes the robot with `f_i e_i`).
    pub forces: SVector<f64, N>,
    /// Normal loads, N.
    pub loads: SVector<f64, N>,
    /// Traction limits `mu N_i / |e_i|` of the rim force, N.
    pub limits: SVector<f64, N>,
    /// Slip speeds `s_i - e_i . v_contact`, m/s.
    pub slip: SVector<f64, N>,
}

/// The state that evolves.
#[derive(Clone, Debug)]
pub struct Plant<const N: usize> {
    /// Parameters.
    pub params: Params<N>,
    /// Time, s.
    pub time: f64,
    /// World position, m.
    pub position: Vector2<f64>,
    /// Heading, rad (not wrapped).
    pub heading: f64,
    /// World velocity, m/s.
    pub velocity: Vector2<f64>,
    /// Angular speed, rad/s.
    pub omega: f64,
    /// Wheel angular speeds, rad/s (positive drives along `d_i`).
    pub wheel_speed: SVector<f64, N>,
    /// Wheel angles, rad.
    pub wheel_angle: SVector<f64, N>,
    /// Motor currents, A.
    pub current: SVector<f64, N>,
    /// Electrical energy drawn from the supply, J.
    pub energy: f64,
    /// Body-frame acceleration of the last step (for the load transfer).
    pub acceleration: Acceleration<f64>,
    /// The last step's contacts.
    pub contacts: Contacts<N>,
}

impl<const N: usize> Default for WheelFaults<N> {
    fn default() -> Self {
        Self { motor_failed: [false; N], lifted: [false; N] }
    }
}

impl<const N: usize> Plant<N> {
    /// At rest at the origin, heading 0.
    pub fn new(params: Params<N>) -> Self {
        let zero = SVector::<f64, N>::zeros();
        Self {
            params,
            time: 0.0,
            position: Vector2::zeros(),
            heading: 0.0,
            velocity: Vector2::zeros(),
            omega: 0.0,
            wheel_speed: zero,
            wheel_angle: zero,
            current: zero,
            energy: 0.0,
            acceleration: Acceleration::zero(),
            contacts: Contacts { forces: zero, loads: zero, limits: zero, slip: zero },
        }
    }

    /// The body twist.
    pub fn body_twist(&self) -> Twist<f64> {
        let (s, c) = self.heading.sin_cos();
        let v = self.velocity;
        Twist::new(c * v.x + s * v.y, -s * v.x + c * v.y, self.omega)
    }

    /// Sets the body twist and rolls every wheel with it (no slip).
    pub fn set_body_twist(&mut self, twist: &Twist<f64>) {
        let (s, c) = self.heading.sin_cos();
        self.velocity = Vector2::new(c * twist.vx - s * twist.vy, s * twist.vx + c * twist.vy);
        self.omega = twist.omega;
        self.wheel_speed = self.params.layout.wheel_speeds(twist) / self.params.wheel_radius;
    }

    /// Rim speeds, m/s.
    pub fn rim_speeds(&self) -> SVector<f64, N> {
        self.wheel_speed * self.params.wheel_radius
    }

    /// Kinetic energy of body and wheels, J.
    pub fn kinetic_energy(&self) -> f64 {
        let p = &self.params;
        0.5 * p.mass * self.velocity.norm_squared()
            + 0.5 * p.inertia * self.omega * self.omega
            + 0.5 * p.wheel_inertia * self.wheel_speed.norm_squared()
    }

    /// The friction coefficient under a world point.
    fn mu_at(floor: &FloorSpec, point: Vector2<f64>) -> f64 {
        let inside =
            |p: &&PatchSpec| point.x >= p.x_min && point.x <= p.x_max && point.y >= p.y_min && point.y <= p.y_max;
        floor.patches.iter().rev().find(inside).map_or(floor.mu, |p| p.mu)
    }

    /// Advances by `h` s.
    pub fn step(&mut self, drive: &Drive<N>, faults: &WheelFaults<N>, h: f64) {
        let p = &self.params;
        let layout = &p.layout;
        let twist = self.body_twist();
        let (sh, ch) = self.heading.sin_cos();
        let on_floor = faults.lifted.map(|l| !l);
        let loads = normal_loads_with(layout, p.mass, p.com_height, &self.acceleration, &on_floor)
            .unwrap_or_else(|_| SVector::zeros());
        let eps = p.floor.slip_speed;
        let mut force_body = Vector2::<f64>::zeros();
        let mut torque = 0.0;
        let mut contacts =
            Contacts { forces: SVector::zeros(), loads, limits: SVector::zeros(), slip: SVector::zeros() };
        let mut rim_force = SVector::<f64, N>::zeros();
        for (k, w) in layout.wheels().iter().enumerate() {
            let r = w.position;
            let vc = Vector2::new(twist.vx - twist.omega * r.y, twist.vy + twist.omega * r.x);
            let e = w.effective_direction();
            let d = w.drive_direction();
            let a = w.motor_axis();
            let (sg, cg) = w.roller_angle.sin_cos();
            let free = d * (-sg) + a * cg;
            let world = self.position + Vector2::new(ch * r.x - sh * r.y, sh * r.x + ch * r.y);
            let mu = Self::mu_at(&p.floor, world);
            let load = loads[k];
            let limit = mu * load / e.norm();
            let rim = self.wheel_speed[k] * p.wheel_radius;
            let slip = rim - e.dot(&vc);
            let f = limit * slip / (slip * slip + eps * eps).sqrt();
            let roller = free.dot(&vc) + rim * sg;
            let touching = if on_floor[k] && load > 0.0 { 1.0 } else { 0.0 };
            let roller_force =
                -touching * (p.floor.roller_viscous * roller + p.floor.roller_coulomb * load * (roller / eps).tanh());
            let contact = e * f + free * roller_force;
            force_body += contact;
            torque += r.x * contact.y - r.y * contact.x;
            rim_force[k] = f;
            contacts.forces[k] = f;
            contacts.limits[k] = limit;
            contacts.slip[k] = slip;
        }

        // Motors and wheels.
        let m = &p.motor;
        let ke = p.back_emf_constant();
        let decay = (-h * m.resistance / m.inductance).exp();
        let mut energy = 0.0;
        for k in 0..N {
            let motor_speed = m.gear_ratio * self.wheel_speed[k];
            let friction = m.gear_ratio
                * (m.viscous_friction * motor_speed + m.coulomb_friction * (motor_speed / MOTOR_FRICTION_SPEED).tanh());
            let axle = match drive {
                Drive::Torques(t) => t[k],
                Drive::Voltages(v) => {
                    if faults.motor_failed[k] {
                        self.current[k] = 0.0;
                    } else {
                        let volts = v[k].clamp(-m.supply_voltage, m.supply_voltage);
                        let steady = (volts - ke * motor_speed) / m.resistance;
                        let i = steady + (self.current[k] - steady) * decay;
                        self.current[k] = i.clamp(-m.current_limit, m.current_limit);
                        energy += volts * self.current[k] * h;
                    }
                    m.efficiency * m.gear_ratio * m.torque_constant * self.current[k]
                }
            };
            let accel = (axle - friction - p.wheel_radius * rim_force[k]) / p.wheel_inertia;
            self.wheel_speed[k] += accel * h;
            self.wheel_angle[k] += self.wheel_speed[k] * h;
        }

        // The body, semi-implicit Euler in the world frame.
        let a_body = force_body / p.mass;
        let omega_dot = torque / p.inertia;
        self.velocity += Vector2::new(ch * a_body.x - sh * a_body.y, sh * a_body.x + ch * a_body.y) * h;
        self.omega += omega_dot * h;
        self.position += self.velocity * h;
        self.heading += self.omega * h;
        self.acceleration = Acceleration::new(a_body.x, a_body.y, omega_dot);
        self.energy += energy;
        self.time += h;
        self.contacts = contacts;
    }

    /// Encoder counts (integer ticks) of every wheel.
    pub fn encoder_ticks(&self) -> [i64; N] {
        let ticks_per_rad =
            self.params.motor.encoder_ticks_per_motor_rev * self.params.motor.gear_ratio / std::f64::consts::TAU;
        let mut out = [0i64; N];
        for (o, a) in out.iter_mut().zip(self.wheel_angle.iter()) {
            *o = (a * ticks_per_rad).floor() as i64;
        }
        out
    }
}
