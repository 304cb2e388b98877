//! Differential-drive kinematics (straight line, spin, arc radius, acceleration limit) and
//! the sonar cone model (a thin pole at the edge of a cone is seen).

use core::f32::consts::{PI, TAU};

use firmware::geometry::{Pose, Vec2, distance, unit, wrap_angle};
use hal_sim::rng::Rng;
use hal_sim::robot::{DiffDrive, DriveError, RobotState};
use hal_sim::sonar::{Measurement, SonarError, SonarModel};
use hal_sim::world::{Rect, World};

fn drive() -> DiffDrive {
    DiffDrive::default()
}

/// Runs `steps` steps of `dt` seconds toward fixed wheel targets.
fn run(s: RobotState, left: f32, right: f32, dt: f32, steps: usize) -> RobotState {
    (0..steps).fold(s, |s, _| drive().step(&s, left, right, dt))
}

fn moving(pose: Pose, left: f32, right: f32) -> RobotState {
    RobotState { pose, left_mps: left, right_mps: right }
}

#[test]
fn equal_wheel_speeds_drive_a_straight_line() {
    let start = Pose::new(1.0, 2.0, 0.5);
    let end = run(moving(start, 0.4, 0.4), 0.4, 0.4, 0.001, 2500);
    let want = start.position + unit(0.5) * 1.0;
    assert!(distance(end.pose.position, want) < 5e-4, "{:?}", end.pose);
    assert!((end.pose.heading_rad - 0.5).abs() < 1e-6);
}

#[test]
fn opposite_wheel_speeds_spin_in_place() {
    // ω = (0.3 − (−0.3)) / 0.3 = 2 rad/s; π/2 s turns by π.
    let start = Pose::new(3.0, 3.0, 0.0);
    let steps = 1571;
    let dt = (PI / 2.0) / steps as f32;
    let end = run(moving(start, -0.3, 0.3), -0.3, 0.3, dt, steps);
    assert!(distance(end.pose.position, start.position) < 1e-6);
    assert!(wrap_angle(end.pose.heading_rad - PI).abs() < 1e-4, "{}", end.pose.heading_rad);
}

#[test]
fn unequal_wheel_speeds_drive_an_arc_of_radius_v_over_omega() {
    let cases: &[(f32, f32)] = &[(0.2, 0.4), (0.4, 0.1), (-0.1, 0.3), (0.5, 0.45)];
    for &(l, r) in cases {
        let d = drive();
        let v = 0.5 * (l + r);
        let omega = (r - l) / d.wheel_base_m;
        let radius = v / omega;
        let start = Pose::new(5.0, 5.0, 0.3);
        // Centre of the turn: to the left of the heading by the signed radius.
        let centre = start.position + Vec2::new(-libm::sinf(0.3), libm::cosf(0.3)) * radius;
        let mut s = moving(start, l, r);
        let steps = 4000;
        let dt = (TAU / omega.abs()) / steps as f32;
        for k in 0..steps {
            s = d.step(&s, l, r, dt);
            if k % 100 == 0 {
                let got = distance(s.pose.position, centre);
                assert!((got - radius.abs()).abs() < 1e-3, "({l}, {r}): {got} vs {}", radius.abs());
            }
        }
        // A full turn comes back to the start.
        assert!(distance(s.pose.position, start.position) < 2e-3, "({l}, {r}) {:?}", s.pose);
    }
}

#[test]
fn arc_integration_is_exact_whatever_the_step() {
    let s = moving(Pose::new(0.0, 0.0, 0.0), 0.2, 0.4);
    let one = drive().step(&s, 0.2, 0.4, 2.0);
    let many = run(s, 0.2, 0.4, 0.002, 1000);
    assert!(distance(one.pose.position, many.pose.position) < 1e-4);
    assert!((one.pose.heading_rad - many.pose.heading_rad).abs() < 1e-4);
}

#[test]
fn wheels_accelerate_at_the_limit_and_saturate_at_max_speed() {
    let d = drive();
    let rest = RobotState::at(Pose::new(0.0, 0.0, 0.0));
    // a = 1 m/s²: after 0.25 s, 0.25 m/s and 0.5·a·t² = 0.03125 m.
    let s = run(rest, 0.5, 0.5, 0.001, 250);
    assert!((s.left_mps - 0.25).abs() < 1e-5 && (s.right_mps - 0.25).abs() < 1e-5);
    assert!((s.pose.position.x - 0.03125).abs() < 1e-5, "{}", s.pose.position.x);
    // A target above the limit is clamped to max_wheel_speed_mps.
    let s = run(rest, 9.0, 9.0, 0.01, 200);
    assert_eq!((s.left_mps, s.right_mps), (d.max_wheel_speed_mps, d.max_wheel_speed_mps));
    // Reversing from +0.5 to −0.5 takes 1 s at 1 m/s².
    let s = run(moving(Pose::new(0.0, 0.0, 0.0), 0.5, 0.5), -0.5, -0.5, 0.001, 500);
    assert!(s.left_mps.abs() < 1e-4);
    // Non-finite inputs are treated as zero.
    let s = d.step(&rest, f32::NAN, f32::INFINITY, f32::NAN);
    assert_eq!(s, rest);
}

#[test]
fn drive_validation_names_the_bad_field() {
    assert_eq!(drive().validate(), Ok(()));
    let cases = [
        (DiffDrive { wheel_base_m: 0.0, ..drive() }, DriveError::WheelBase),
        (DiffDrive { radius_m: f32::NAN, ..drive() }, DriveError::Radius),
        (DiffDrive { max_wheel_speed_mps: -1.0, ..drive() }, DriveError::MaxWheelSpeed),
        (DiffDrive { max_wheel_accel_mps2: f32::INFINITY, ..drive() }, DriveError::MaxWheelAccel),
    ];
    for (d, want) in cases {
        assert_eq!(d.validate(), Err(want));
    }
}

fn room() -> World<'static> {
    World::new(Vec2::new(12.0, 12.0)).unwrap()
}

/// A 2 cm square pole centred at `c`.
fn pole(w: &mut World<'_>, c: Vec2) {
    w.add_rect(Rect {
        corner: c - Vec2::new(0.01, 0.01),
        length_m: 0.02,
        width_m: 0.02,
        heading_rad: 0.0,
    })
    .unwrap();
}

#[test]
fn a_thin_pole_at_the_edge_of_a_cone_is_seen_and_one_just_outside_is_not() {
    let sonar = SonarModel::default();
    let robot = Pose::new(6.0, 6.0, 0.0);
    let face = sonar.transducer_pose(robot, 0).unwrap();
    assert!(distance(face.position, Vec2::new(6.2, 6.0)) < 1e-6);
    let half = 0.5 * sonar.beam_rad;
    for side in [1.0, -1.0] {
        let mut w = room();
        pole(&mut w, face.position + unit(side * half) * 2.0);
        let got = sonar.true_echo_m(&w, robot, 0, sonar.range_m).expect("pole at the edge is seen");
        assert!((got - 2.0).abs() < 0.015, "{got}");
        let mut w = room();
        pole(&mut w, face.position + unit(side * (half + 0.03)) * 2.0);
        assert_eq!(sonar.true_echo_m(&w, robot, 0, sonar.range_m), None);
    }
}

#[test]
fn transducers_ring_the_body_and_nothing_in_range_is_no_echo() {
    let sonar = SonarModel::default();
    let robot = Pose::new(6.0, 6.0, 0.5);
    for i in 0..16 {
        let p = sonar.transducer_pose(robot, i).unwrap();
        let axis = 0.5 + i as f32 * TAU / 16.0;
        assert!(distance(p.position, robot.position + unit(axis) * 0.2) < 1e-5);
        assert!(wrap_angle(p.heading_rad - axis).abs() < 1e-5);
    }
    assert_eq!(sonar.transducer_pose(robot, 16), None);
    // The room's walls are 5.8 m from every face: beyond ε = 3 m.
    let mut rng = Rng::new(1);
    assert_eq!(sonar.measure(&room(), robot, 3, 3.0, &mut rng), Measurement::NoEcho);
    // Range is measured from the face: a wall 1 m from the centre is 0.8 m away.
    let near = Pose::new(1.0, 6.0, PI);
    let d = sonar.true_echo_m(&room(), near, 0, 3.0).unwrap();
    assert!((d - 0.8).abs() < 1e-5, "{d}");
}

#[test]
fn sonar_validation_names_the_bad_field() {
    let ok = SonarModel::default();
    assert_eq!(ok.validate(), Ok(()));
    let cases = [
        (SonarModel { count: 0, ..ok }, SonarError::Count),
        (SonarModel { count: 17, ..ok }, SonarError::Count),
        (SonarModel { range_m: 0.0, ..ok }, SonarError::Range),
        (SonarModel { beam_rad: -0.1, ..ok }, SonarError::Beam),
        (SonarModel { rays_per_beam: 0, ..ok }, SonarError::RaysPerBeam),
        (SonarModel { noise_m: f32::NAN, ..ok }, SonarError::Noise),
        (SonarModel { dropout: 1.5, ..ok }, SonarError::Dropout),
        (SonarModel { ranging_time_us: 0, ..ok }, SonarError::RangingTime),
        (SonarModel { mount_radius_m: -0.2, ..ok }, SonarError::MountRadius),
    ];
    for (m, want) in cases {
        assert_eq!(m.validate(), Err(want), "{m:?}");
    }
}
