//! Reproduction of the paper's numbers (Rojas & Gloye, "Omnidirectional control").
//!
//! **Frame mapping**, stated once and used by every test: the paper draws y forward and x
//! to the right and writes `R omega` instead of `omega`. Its twist is
//! `v_p = (vx_p, vy_p, R omega) = T (vx, vy, omega)` with our twist `(vx, vy, omega)`
//! (x forward, y left) and `T = [[0,-1,0],[1,0,0],[0,0,R]]`; its accelerations
//! `(ax_p, ay_p, R omega_dot)` map by the same `T`. Hence `D_paper = D T^-1`,
//! `D+_paper = T D+`, `C_alpha = T C`, while wheel-space products (`D D+`, `D C`) and the
//! wheel order (1 front-right, 2 front-left, 3 rear-left, 4 rear-right) are the same.
//! Where the paper's print is wrong, the test says so and names the erratum of
//! `docs/ERRATA.md`.

use approx::assert_relative_eq;
use nalgebra::{Matrix3, Matrix3x4, Matrix4, Matrix4x3, Vector3, Vector4};
use omni::{Acceleration, Layout, Robot, Twist};

const M: f64 = 2.5;
const ALPHA: f64 = 0.5;
const R: f64 = 0.08;

fn t(r: f64) -> Matrix3<f64> {
    Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, r)
}

fn t_inv(r: f64) -> Matrix3<f64> {
    t(r).try_inverse().expect("T is invertible")
}

fn angles() -> impl Iterator<Item = f64> {
    (1..18).map(|k| (5.0 * k as f64).to_radians())
}

fn symmetric(phi: f64) -> (Layout<f64, 4>, Robot<f64, 4>) {
    let l = Layout::symmetric4(phi, R).expect("valid layout");
    let robot = Robot::with_alpha(l.clone(), M, ALPHA).expect("valid robot");
    (l, robot)
}

/// Section 3: the velocity coupling matrix D of the symmetric robot.
#[test]
fn section3_symmetric_d() {
    for phi in angles() {
        let (s, c) = phi.sin_cos();
        let (l, _) = symmetric(phi);
        #[rustfmt::skip]
        let printed = Matrix4x3::new(-s, c, 1.0, -s, -c, 1.0, s, -c, 1.0, s, c, 1.0);
        assert_relative_eq!(l.velocity_coupling() * t_inv(R), printed, epsilon = 1e-12);
        // Driving forward gives the paper's (1,-1,-1,1) pattern, times cos(phi).
        let fwd = l.wheel_speeds(&Twist::new(1.0, 0.0, 0.0));
        assert_relative_eq!(fwd, Vector4::new(c, -c, -c, c), epsilon = 1e-12);
        // "When the robot moves with speed 1 to the right, the wheels rotate with speed sin(phi)".
        let right = l.wheel_speeds(&Twist::new(0.0, -1.0, 0.0));
        assert_relative_eq!(right, Vector4::new(-s, -s, s, s), epsilon = 1e-12);
    }
}

/// Section 3: the closed-form D+ of the symmetric robot, D D+ and I - D D+ (Section 9).
#[test]
fn section3_and_9_symmetric_pinv_and_projector() {
    for phi in angles() {
        let (s, c) = phi.sin_cos();
        let (l, _) = symmetric(phi);
        #[rustfmt::skip]
        let printed = Matrix3x4::new(
            -1.0 / s, -1.0 / s, 1.0 / s, 1.0 / s,
            1.0 / c, -1.0 / c, -1.0 / c, 1.0 / c,
            1.0, 1.0, 1.0, 1.0,
        ) / 4.0;
        assert_relative_eq!(t(R) * l.velocity_coupling_pinv(), printed, epsilon = 1e-12);
        #[rustfmt::skip]
        let ddp = Matrix4::new(
            3.0, 1.0, -1.0, 1.0, 1.0, 3.0, 1.0, -1.0, -1.0, 1.0, 3.0, 1.0, 1.0, -1.0, 1.0, 3.0,
        ) / 4.0;
        assert_relative_eq!(l.velocity_coupling() * l.velocity_coupling_pinv(), ddp, epsilon = 1e-12);
        #[rustfmt::skip]
        let p = Matrix4::new(
            1.0, -1.0, 1.0, -1.0, -1.0, 1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0, -1.0, 1.0, -1.0, 1.0,
        ) / 4.0;
        assert_relative_eq!(l.projector(), p, epsilon = 1e-12);
    }
}

/// Section 9: the consistency check reduces to v1 - v2 + v3 - v4 = 0, whatever phi, and the
/// speeds for rotation (1,1,1,1), forward (1,-1,-1,1) and sideways (-1,-1,1,1) pass it.
#[test]
fn section9_check_is_v1_minus_v2_plus_v3_minus_v4() {
    let k = Vector4::new(1.0, -1.0, 1.0, -1.0);
    for phi in angles() {
        let (l, _) = symmetric(phi);
        for m in
            [Vector4::new(0.3, -1.2, 0.7, 2.0), Vector4::new(1.0, 0.0, 0.0, 0.0), Vector4::new(-0.5, 0.25, 4.0, 1.0)]
        {
            let check = m[0] - m[1] + m[2] - m[3];
            assert_relative_eq!(l.slip_residual(&m), k * (check / 4.0), epsilon = 1e-12);
            // Section 10's correction m - (v1 - v2 + v3 - v4)/4 (1,-1,1,-1).
            assert_relative_eq!(l.make_consistent(&m), m - k * (check / 4.0), epsilon = 1e-12);
        }
        for m in
            [Vector4::new(1.0, 1.0, 1.0, 1.0), Vector4::new(1.0, -1.0, -1.0, 1.0), Vector4::new(-1.0, -1.0, 1.0, 1.0)]
        {
            assert!(l.is_consistent(&m, 1e-12));
        }
        // The kernel of C_alpha is spanned by (1,-1,1,-1) (Section 10).
        let g = l.kernel_vector(0).expect("one kernel vector");
        assert_relative_eq!(g, k / 2.0, epsilon = 1e-12);
    }
}

/// Section 2: the force coupling matrix C_alpha and Section 3's D C_alpha.
#[test]
fn section2_and_3_force_coupling() {
    for phi in angles() {
        let (s, c) = phi.sin_cos();
        let (l, robot) = symmetric(phi);
        #[rustfmt::skip]
        let printed = Matrix3x4::new(
            -s, -s, s, s,
            c, -c, -c, c,
            1.0 / ALPHA, 1.0 / ALPHA, 1.0 / ALPHA, 1.0 / ALPHA,
        ) / M;
        assert_relative_eq!(t(R) * robot.force_coupling(), printed, epsilon = 1e-12);
        let a = s * s - c * c;
        #[rustfmt::skip]
        let dc = Matrix4::repeat(1.0 / (M * ALPHA))
            + Matrix4::new(1.0, a, -1.0, -a, a, 1.0, -a, -1.0, -1.0, -a, 1.0, a, -a, -1.0, a, 1.0) / M;
        assert_relative_eq!(l.velocity_coupling() * robot.force_coupling(), dc, epsilon = 1e-12);
        // Forces working against each other, f1 = f3 = 1, f2 = f4 = -1: the robot stands still.
        let acc = robot.accelerations(&Vector4::new(1.0, -1.0, 1.0, -1.0)).to_vector();
        assert_relative_eq!(acc, Vector3::zeros(), epsilon = 1e-12);
    }
}

/// Section 5: the forward, sideways and rotation force vectors of the symmetric robot.
#[test]
fn section5_force_vectors() {
    for phi in angles() {
        let (s, c) = phi.sin_cos();
        let (_, robot) = symmetric(phi);
        // p = (1,-1,-1,1): forward (our +x) at 4 cos(phi) / M.
        let p = robot.accelerations(&Vector4::new(1.0, -1.0, -1.0, 1.0));
        assert_relative_eq!(p.to_vector(), Vector3::new(4.0 * c / M, 0.0, 0.0), epsilon = 1e-12);
        // The paper prints q = (1,-1,-1,1), the same as p (erratum E2): that is not sideways.
        // The sideways vector is q = (-1,-1,1,1): to the right (our -y) at 4 sin(phi) / M.
        let q = robot.accelerations(&Vector4::new(-1.0, -1.0, 1.0, 1.0));
        assert_relative_eq!(q.to_vector(), Vector3::new(0.0, -4.0 * s / M, 0.0), epsilon = 1e-12);
        // r = (1,1,1,1): pure rotation, omega_dot = 4 / (alpha M R) (erratum E7 for the first form).
        let r = robot.accelerations(&Vector4::new(1.0, 1.0, 1.0, 1.0));
        assert_relative_eq!(r.to_vector(), Vector3::new(0.0, 0.0, 4.0 / (ALPHA * M * R)), epsilon = 1e-9);
        // ax/sin(phi) q + ay/cos(phi) p accelerates along (ax_p, ay_p) without rotating.
        let (ax_p, ay_p) = (0.3, -0.7);
        let f = Vector4::new(-1.0, -1.0, 1.0, 1.0) * (ax_p / s) + Vector4::new(1.0, -1.0, -1.0, 1.0) * (ay_p / c);
        let paper = t(R) * robot.accelerations(&f).to_vector();
        assert_relative_eq!(paper, Vector3::new(ax_p, ay_p, 0.0) * (4.0 / M), epsilon = 1e-12);
        // The least-energy forces for a pure forward acceleration are a multiple of p.
        let least = robot.forces(&Acceleration::new(1.0, 0.0, 0.0));
        assert_relative_eq!(least, Vector4::new(1.0, -1.0, -1.0, 1.0) * (M / (4.0 * c)), epsilon = 1e-12);
    }
}

/// Section 6: the asymmetric robot, front axes at phi, rear at theta.
#[test]
fn section6_asymmetric_robot() {
    for (phi, theta) in [(30f64, 45f64), (20.0, 60.0), (45.0, 30.0), (33.0, 50.0)] {
        let (phi, theta) = (phi.to_radians(), theta.to_radians());
        let (sp, cp, st, ct) = (phi.sin(), phi.cos(), theta.sin(), theta.cos());
        let l = Layout::asymmetric4(phi, theta, R).expect("valid layout");
        let robot = Robot::with_alpha(l.clone(), M, ALPHA).expect("valid robot");
        #[rustfmt::skip]
        let d_printed = Matrix4x3::new(-sp, cp, 1.0, -sp, -cp, 1.0, st, -ct, 1.0, st, ct, 1.0);
        assert_relative_eq!(l.velocity_coupling() * t_inv(R), d_printed, epsilon = 1e-12);
        let ia = 1.0 / ALPHA;
        #[rustfmt::skip]
        let c_printed = Matrix3x4::new(-sp, -sp, st, st, cp, -cp, -ct, ct, ia, ia, ia, ia) / M;
        assert_relative_eq!(t(R) * robot.force_coupling(), c_printed, epsilon = 1e-12);
        // D+: the printed form with its two errors corrected (erratum E3).
        let i = 1.0 / (2.0 * sp + 2.0 * st);
        let j = cp / (2.0 * cp * cp + 2.0 * ct * ct);
        let k = st / (2.0 * sp + 2.0 * st);
        let l_corr = ct / (2.0 * cp * cp + 2.0 * ct * ct);
        #[rustfmt::skip]
        let corrected = Matrix3x4::new(-i, -i, i, i, j, -j, -l_corr, l_corr, k, k, 0.5 - k, 0.5 - k);
        assert_relative_eq!(t(R) * l.velocity_coupling_pinv(), corrected, epsilon = 1e-12);
        #[rustfmt::skip]
        let printed = Matrix3x4::new(-i, -i, i, i, j, -j, -(1.0 - j), 1.0 - j, k, k, 1.0 - k, 1.0 - k);
        assert!((printed * d_printed - Matrix3::identity()).amax() > 0.1, "the printed D+ is not a left inverse");
        // D C_alpha.
        let a = sp * sp - cp * cp;
        let d = st * st - ct * ct;
        let b = -sp * st - cp * ct;
        let c = -sp * st + cp * ct;
        #[rustfmt::skip]
        let dc = Matrix4::repeat(1.0 / (M * ALPHA))
            + Matrix4::new(1.0, a, b, c, a, 1.0, c, b, b, c, 1.0, d, c, b, d, 1.0) / M;
        assert_relative_eq!(l.velocity_coupling() * robot.force_coupling(), dc, epsilon = 1e-12);
        // (-1,-1,1,1): sideways, (ax_p, ay_p, R omega_dot) = 2 (sin phi + sin theta, 0, 0) / M (E4) ...
        let f = Vector4::new(-1.0, -1.0, 1.0, 1.0);
        let acc = t(R) * robot.accelerations(&f).to_vector();
        assert_relative_eq!(acc, Vector3::new(2.0 * (sp + st) / M, 0.0, 0.0), epsilon = 1e-12);
        // ... and front and rear speed increments that differ (E5: times dt / M).
        let dt = 0.01;
        let front = -1.0 + b + c - a;
        let rear = 1.0 - b - c + d;
        let want = Vector4::new(front, front, rear, rear) * (dt / M);
        assert_relative_eq!(robot.wheel_speed_increments(&f, dt), want, epsilon = 1e-12);
        assert!((front + rear).abs() > 1e-3 || (phi - theta).abs() < 1e-9);
    }
}

/// Section 11: driving without motor 1. The vectors p, q, r and "half as fast".
#[test]
fn section11_without_motor_1() {
    for phi in angles() {
        let (s, c) = phi.sin_cos();
        let (l, robot) = symmetric(phi);
        let paper = |f: Vector4<f64>| t(R) * robot.accelerations(&f).to_vector();
        // p = (0,0,-1,1) forward, q = (0,-1,1,0) sideways to the right, r = (0,1,0,1) rotation.
        assert_relative_eq!(
            paper(Vector4::new(0.0, 0.0, -1.0, 1.0)),
            Vector3::new(0.0, 2.0 * c / M, 0.0),
            epsilon = 1e-12
        );
        assert_relative_eq!(
            paper(Vector4::new(0.0, -1.0, 1.0, 0.0)),
            Vector3::new(2.0 * s / M, 0.0, 0.0),
            epsilon = 1e-12
        );
        let rot = paper(Vector4::new(0.0, 1.0, 0.0, 1.0));
        assert_relative_eq!(rot, Vector3::new(0.0, 0.0, 2.0 / (ALPHA * M)), epsilon = 1e-12);
        // "The only torque combinations with such properties": with f1 = 0 the three healthy
        // columns of C are independent, so each acceleration has exactly one force vector.
        let healthy = robot.force_coupling().fixed_columns::<3>(1).into_owned();
        assert!(healthy.determinant().abs() > 1e-6);
        // Half as fast: half the effective motors forward and sideways.
        let mask = [false, true, true, true];
        assert_relative_eq!(l.effective_motors_with(0.0, &mask).unwrap(), 2.0 * c, epsilon = 1e-9);
        assert_relative_eq!(
            l.effective_motors_with(-core::f64::consts::FRAC_PI_2, &mask).unwrap(),
            2.0 * s,
            epsilon = 1e-9
        );
    }
}

/// Fig. 4: effective motors of the symmetric robot, 4 cos(phi) forward and 4 sin(phi)
/// sideways. At phi = 30 degrees that is 3.46 and 2.0, not the text's 3.7 and 1.8 (E1).
#[test]
fn fig4_effective_motors() {
    for phi in angles() {
        let (l, _) = symmetric(phi);
        assert_relative_eq!(l.effective_motors(0.0).unwrap(), 4.0 * phi.cos(), epsilon = 1e-9);
        assert_relative_eq!(l.effective_motors(core::f64::consts::PI).unwrap(), 4.0 * phi.cos(), epsilon = 1e-9);
        assert_relative_eq!(l.effective_motors(core::f64::consts::FRAC_PI_2).unwrap(), 4.0 * phi.sin(), epsilon = 1e-9);
    }
    let (l30, _) = symmetric(30f64.to_radians());
    assert_relative_eq!(l30.effective_motors(0.0).unwrap(), 3.4641, epsilon = 1e-4);
    assert_relative_eq!(l30.effective_motors(core::f64::consts::FRAC_PI_2).unwrap(), 2.0, epsilon = 1e-9);
    assert_relative_eq!(l30.effective_motors(45f64.to_radians()).unwrap(), 1.7932, epsilon = 1e-4);
    // "Diagonally ... the force of two motors" holds for phi = 45 degrees.
    let (l45, _) = symmetric(45f64.to_radians());
    assert_relative_eq!(l45.effective_motors(45f64.to_radians()).unwrap(), 2.0, epsilon = 1e-9);
}

/// Fig. 9: the share of the motion provided by the rollers.
#[test]
fn fig9_roller_share() {
    let share = |phi_deg: f64, heading_deg: f64| {
        symmetric(phi_deg.to_radians()).0.roller_share(heading_deg.to_radians()).unwrap()
    };
    // phi = 45: about 30 % in every direction.
    for h in (0..72).map(|k| 5.0 * k as f64) {
        assert_relative_eq!(share(45.0, h), 1.0 - 0.5f64.sqrt(), epsilon = 1e-12);
    }
    // phi = 30: under 15 % forward, about 50 % sideways.
    assert!(share(30.0, 0.0) < 0.15);
    assert_relative_eq!(share(30.0, 90.0), 0.5, epsilon = 1e-12);
    // phi = 9: over 80 % sideways.
    assert!(share(9.0, 90.0) > 0.80);
}

/// Section 7: with motor axes near 90 degrees, a wheel-speed limit v gives a forward top
/// speed v / cos(phi).
#[test]
fn section7_forward_top_speed() {
    for phi in angles() {
        let (l, _) = symmetric(phi);
        assert_relative_eq!(l.top_speed(0.0, 2.0).unwrap(), 2.0 / phi.cos(), epsilon = 1e-9);
    }
}
