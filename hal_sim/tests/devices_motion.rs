//! Motor channels (TB6612 truth table, duty → wheel speed), collisions (stop at contact,
//! counted once, never passed through), and the simulated clock and delay.

use core::cell::RefCell;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{OutputPin, StatefulOutputPin};
use embedded_hal::pwm::SetDutyCycle;
use firmware::geometry::{Pose, Vec2};
use hal_sim::devices::{COAST_DECEL_FRACTION, Devices, MAX_DUTY, Side, SimCore};
use hal_sim::robot::DiffDrive;
use hal_sim::sonar::SonarModel;
use hal_sim::testkit;
use hal_sim::world::{Rect, World};

fn room() -> World<'static> {
    World::new(Vec2::new(12.0, 12.0)).unwrap()
}

fn core_at<'w>(world: &'w World<'static>, pose: Pose) -> RefCell<SimCore<'w, 'static>> {
    testkit::core(world, SonarModel::default(), pose, 3)
}

/// Sets one channel's pins and duty.
fn set(dev: &mut Devices<'_, '_, '_>, side: Side, in1: bool, in2: bool, duty: u16) {
    let (pwm, a, b) = match side {
        Side::Left => (&mut dev.left_pwm, &mut dev.left_in1, &mut dev.left_in2),
        Side::Right => (&mut dev.right_pwm, &mut dev.right_in1, &mut dev.right_in2),
    };
    a.set_state(in1.into()).unwrap();
    b.set_state(in2.into()).unwrap();
    pwm.set_duty_cycle(duty).unwrap();
}

fn both(dev: &mut Devices<'_, '_, '_>, in1: bool, in2: bool, duty: u16) {
    set(dev, Side::Left, in1, in2, duty);
    set(dev, Side::Right, in1, in2, duty);
}

#[test]
fn the_h_bridge_truth_table_sets_wheel_targets() {
    let world = room();
    let cell = core_at(&world, Pose::new(6.0, 6.0, 0.0));
    let mut dev = Devices::new(&cell);
    assert_eq!(dev.left_pwm.max_duty_cycle(), MAX_DUTY);
    let vmax = DiffDrive::default().max_wheel_speed_mps;
    // (in1, in2, duty, wheel speed after 2 s)
    let cases = [
        (true, false, 1000, vmax),
        (true, false, 500, 0.5 * vmax),
        (false, true, 1000, -vmax),
        (false, true, 200, -0.2 * vmax),
        (true, true, 1000, 0.0),
        (false, false, 1000, 0.0),
    ];
    for (in1, in2, duty, want) in cases {
        both(&mut dev, in1, in2, duty);
        cell.borrow_mut().advance(2_000_000);
        let s = cell.borrow().state();
        assert!((s.left_mps - want).abs() < 1e-5, "({in1}, {in2}, {duty}): {}", s.left_mps);
        assert!((s.right_mps - want).abs() < 1e-5);
        cell.borrow_mut().reset_pose(Pose::new(6.0, 6.0, 0.0));
    }
    assert!(dev.left_in1.is_set_low().unwrap() && dev.left_in2.is_set_low().unwrap());
    assert_eq!(dev.left_pwm.set_duty_cycle(MAX_DUTY + 1), Err(embedded_hal::pwm::ErrorKind::Other));
}

#[test]
fn brake_stops_at_full_deceleration_and_coast_slower() {
    let world = room();
    let a = DiffDrive::default().max_wheel_accel_mps2;
    for (in1, in2, decel) in [(true, true, a), (false, false, a * COAST_DECEL_FRACTION)] {
        let cell = core_at(&world, Pose::new(1.0, 6.0, 0.0));
        let mut dev = Devices::new(&cell);
        both(&mut dev, true, false, 500); // 0.25 m/s
        cell.borrow_mut().advance(1_000_000);
        both(&mut dev, in1, in2, 500);
        cell.borrow_mut().advance(100_000);
        let v = cell.borrow().state().left_mps;
        assert!((v - (0.25 - 0.1 * decel)).abs() < 1e-5, "({in1}, {in2}): {v}");
    }
}

#[test]
fn the_robot_drives_where_its_wheels_take_it() {
    let world = room();
    let cell = core_at(&world, Pose::new(2.0, 6.0, 0.0));
    let mut dev = Devices::new(&cell);
    both(&mut dev, true, false, 1000);
    // 0.5 s to reach 0.5 m/s (0.125 m), then 0.5 m/s for 3.5 s (1.75 m).
    cell.borrow_mut().advance(4_000_000);
    let p = cell.borrow().pose();
    assert!((p.position.x - 3.875).abs() < 1e-3, "{p:?}");
    assert!((p.position.y - 6.0).abs() < 1e-5 && p.heading_rad.abs() < 1e-6);
    // Spin: left reverse, right forward.
    set(&mut dev, Side::Left, false, true, 600);
    set(&mut dev, Side::Right, true, false, 600);
    cell.borrow_mut().advance(3_000_000);
    let s = cell.borrow().state();
    assert!((s.left_mps + 0.3).abs() < 1e-5 && (s.right_mps - 0.3).abs() < 1e-5);
    assert_eq!(cell.borrow().collisions(), 0);
}

#[test]
fn a_collision_stops_the_robot_at_contact_and_counts_once() {
    let world = room();
    let cell = core_at(&world, Pose::new(10.0, 6.0, 0.0));
    let mut dev = Devices::new(&cell);
    let r = DiffDrive::default().radius_m;
    both(&mut dev, true, false, 1000);
    // Keep pushing into the wall at x = 12 for 10 s.
    for _ in 0..1000 {
        cell.borrow_mut().advance(10_000);
        let c = cell.borrow();
        assert!(world.clearance(c.pose().position) >= r - 1e-6, "never inside the wall");
    }
    {
        let c = cell.borrow();
        assert_eq!(c.collisions(), 1);
        assert!(c.in_contact());
        let gap = world.clearance(c.pose().position) - r;
        assert!((0.0..1e-3).contains(&gap), "stopped {gap} m from contact");
        assert_eq!(c.state().left_mps, 0.0, "contact stops the wheels");
    }
    // Spinning in place at contact is no new collision.
    set(&mut dev, Side::Left, false, true, 300);
    set(&mut dev, Side::Right, true, false, 300);
    cell.borrow_mut().advance(1_000_000);
    assert_eq!(cell.borrow().collisions(), 1);
    // Back off, then drive into the wall again: a second event.
    cell.borrow_mut().reset_pose(Pose::new(11.0, 6.0, 0.0));
    both(&mut dev, false, true, 1000);
    cell.borrow_mut().advance(2_000_000);
    assert!(!cell.borrow().in_contact());
    both(&mut dev, true, false, 1000);
    cell.borrow_mut().advance(10_000_000);
    assert_eq!(cell.borrow().collisions(), 2);
    cell.borrow_mut().clear_collisions();
    assert_eq!(cell.borrow().collisions(), 0);
}

#[test]
fn a_thin_wall_is_never_passed_through() {
    let mut world = room();
    // A 1 mm thick wall across the room at x = 6.
    world
        .add_rect(Rect {
            corner: Vec2::new(6.0, 0.0),
            length_m: 0.001,
            width_m: 12.0,
            heading_rad: 0.0,
        })
        .unwrap();
    let drive =
        DiffDrive { max_wheel_speed_mps: 5.0, max_wheel_accel_mps2: 50.0, ..DiffDrive::default() };
    let cell = RefCell::new(SimCore::new(
        &world,
        drive,
        SonarModel::default(),
        Pose::new(4.0, 6.0, 0.3),
        1,
    ));
    let mut dev = Devices::new(&cell);
    both(&mut dev, true, false, 1000);
    cell.borrow_mut().advance(5_000_000);
    let c = cell.borrow();
    assert!(c.pose().position.x < 6.0 - 0.2 + 1e-3, "{:?}", c.pose());
    assert_eq!(c.collisions(), 1);
}

#[test]
fn the_clock_and_delay_move_simulated_time() {
    let world = room();
    let cell = core_at(&world, Pose::new(6.0, 6.0, 0.0));
    let mut dev = Devices::new(&cell);
    assert_eq!(dev.clock.now_us(), 0);
    dev.delay.delay_ms(65);
    assert_eq!(dev.clock.now_us(), 65_000);
    dev.delay.delay_us(7);
    assert_eq!(dev.clock.now_us(), 65_007);
    dev.delay.delay_ns(600);
    assert_eq!(dev.clock.now_us(), 65_007, "sub-µs remainders wait");
    dev.delay.delay_ns(600);
    assert_eq!(dev.clock.now_us(), 65_008);
    // The robot moves during a delay.
    both(&mut dev, true, false, 1000);
    dev.delay.delay_ms(1000);
    assert!(cell.borrow().pose().position.x > 6.3);
    assert_eq!(cell.borrow().time_us(), dev.clock.now_us());
}
