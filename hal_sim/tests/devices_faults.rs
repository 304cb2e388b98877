//! Each simulated fault at the device it wraps: the echo faults (crosstalk, specular misses,
//! ghosts) in the rangings, the bus faults (dead, stuck, timeouts) on the I2C bus, wheel slip
//! and the encoders, the drifting encoder and a failing motor channel; and a world that
//! changes (timed shapes, movers) as the devices see it.

use core::cell::RefCell;

use embedded_hal::digital::OutputPin;
use embedded_hal::i2c::{Error as _, ErrorKind, I2c, NoAcknowledgeSource};
use embedded_hal::pwm::SetDutyCycle;
use firmware::drivers::encoder::{Encoder, ErrorKind as EncoderErrorKind, ErrorType};
use firmware::geometry::{Pose, Vec2};
use hal_sim::devices::{
    BridgePin, Devices, ENCODER_TICKS_PER_M, MAX_DUTY, Side, SimClock, SimCore, SimI2c, SimPin,
    SimPwm,
};
use hal_sim::faults::{
    BusFault, DriftingEncoder, Faults, FaultsError, FaultyI2c, FaultyPin, FaultyPwm, GHOST_MIN_M,
    MotorFault,
};
use hal_sim::robot::DiffDrive;
use hal_sim::sonar::SonarModel;
use hal_sim::testkit;
use hal_sim::world::{Presence, Rect, When, World};

/// A ranging of transducer `index` on `bus`, read in centimetres after its ranging time.
fn range_cm(core: &RefCell<SimCore<'_, '_>>, bus: &mut impl I2c, index: u8) -> Option<u16> {
    let address = 0x70 + index;
    bus.write(address, &[0x00, 0x51]).ok()?;
    core.borrow_mut().advance(65_000);
    let mut b = [0u8; 2];
    bus.write_read(address, &[0x02], &mut b).ok()?;
    Some(u16::from_be_bytes(b))
}

fn faulty_core<'w>(
    world: &'w World<'static>,
    pose: Pose,
    faults: Faults,
) -> RefCell<SimCore<'w, 'static>> {
    let core = SimCore::new(world, DiffDrive::default(), SonarModel::default(), pose, 3);
    RefCell::new(core.with_faults(&faults, 100_000, 3))
}

#[test]
fn every_fault_is_off_by_default_and_each_bound_is_named() {
    assert_eq!(Faults::default(), Faults::NONE);
    let cases = [
        (Faults { crosstalk: -0.1, ..Faults::NONE }, FaultsError::Crosstalk),
        (Faults { specular_rad: 2.0, ..Faults::NONE }, FaultsError::Specular),
        (Faults { ghost: f32::NAN, ..Faults::NONE }, FaultsError::Ghost),
        (Faults { stuck: 1 << 8, ..Faults::NONE }, FaultsError::Stuck),
        (Faults { dead: 1 << 15, ..Faults::NONE }, FaultsError::Dead),
        (Faults { bus_timeout: 1.5, ..Faults::NONE }, FaultsError::BusTimeout),
        (Faults { wheel_slip: 0.95, ..Faults::NONE }, FaultsError::WheelSlip),
        (Faults { odometry_drift_rad_per_m: 2.0, ..Faults::NONE }, FaultsError::OdometryDrift),
    ];
    for (faults, error) in cases {
        assert_eq!(faults.validate(8), Err(error), "{faults:?}");
    }
    assert_eq!(Faults { dead: 1 << 15, ..Faults::NONE }.validate(16), Ok(()));
    assert_eq!(FaultsError::Specular.field(), "specular_deg");
}

#[test]
fn a_dead_transducer_never_answers_and_the_others_do() {
    let world = testkit::wall_world(8.0);
    let faults = Faults { dead: 1 << 0, ..Faults::NONE };
    let core = faulty_core(&world, Pose::new(6.0, 6.0, 0.0), faults);
    let mut bus = FaultyI2c::new(SimI2c::new(&core), &faults, 3);
    let e = bus.write(0x70, &[0x00, 0x51]).unwrap_err();
    assert_eq!(e, BusFault::NoAnswer);
    assert_eq!(e.kind(), ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address));
    assert_eq!(range_cm(&core, &mut bus, 4), Some(0), "transducer 4 looks up the room: no echo");
    assert_eq!(range_cm(&core, &mut bus, 1).map(|cm| cm > 180), Some(true), "1 sees the wall");
}

#[test]
fn a_stuck_transducer_repeats_its_first_echo_wherever_the_robot_goes() {
    let world = testkit::wall_world(8.0);
    let faults = Faults { stuck: 1 << 0, ..Faults::NONE };
    let core = faulty_core(&world, Pose::new(6.0, 6.0, 0.0), faults);
    let mut bus = FaultyI2c::new(SimI2c::new(&core), &faults, 3);
    assert_eq!(range_cm(&core, &mut bus, 0), Some(180));
    core.borrow_mut().reset_pose(Pose::new(7.0, 6.0, 0.0));
    assert_eq!(range_cm(&core, &mut bus, 0), Some(180), "stuck at its first reading");
    // Still busy while ranging: the registers read 0xFF as ever.
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    let mut b = [0u8; 2];
    bus.write_read(0x70, &[0x02], &mut b).unwrap();
    assert_eq!(b, [0xFF, 0xFF]);
    // A healthy transducer moves with the robot.
    let mut healthy = FaultyI2c::new(SimI2c::new(&core), &Faults::NONE, 3);
    core.borrow_mut().advance(65_000);
    assert_eq!(range_cm(&core, &mut healthy, 0), Some(80));
}

#[test]
fn timeouts_come_at_their_rate_and_fail_with_kind_other() {
    let world = World::new(Vec2::new(12.0, 12.0)).unwrap();
    let never = Faults { bus_timeout: 0.0, ..Faults::NONE };
    let always = Faults { bus_timeout: 1.0, ..Faults::NONE };
    let some = Faults { bus_timeout: 0.25, ..Faults::NONE };
    let core = faulty_core(&world, Pose::new(6.0, 6.0, 0.0), Faults::NONE);
    let mut ok = FaultyI2c::new(SimI2c::new(&core), &never, 1);
    assert!((0..100).all(|_| ok.write(0x70, &[0x01, 31]).is_ok()));
    let mut bad = FaultyI2c::new(SimI2c::new(&core), &always, 1);
    let e = bad.write(0x70, &[0x01, 31]).unwrap_err();
    assert_eq!(e, BusFault::Timeout);
    assert_eq!(e.kind(), ErrorKind::Other);
    let mut quarter = FaultyI2c::new(SimI2c::new(&core), &some, 1);
    let failed = (0..4000).filter(|_| quarter.write(0x70, &[0x01, 31]).is_err()).count();
    assert!((800..1200).contains(&failed), "{failed} of 4000 at 0.25");
}

#[test]
fn crosstalk_hears_a_neighbours_shorter_echo() {
    let mut world = World::new(Vec2::new(12.0, 12.0)).unwrap();
    // A post in front of transducer 1 (22.5° left of the heading), 0.8 m from its face.
    let axis = 22.5f32.to_radians();
    let centre = Vec2::new(6.0, 6.0) + Vec2::new(axis.cos(), axis.sin()) * 1.1;
    world
        .add_rect(Rect {
            corner: centre - Vec2::new(0.1, 0.1),
            length_m: 0.2,
            width_m: 0.2,
            heading_rad: 0.0,
        })
        .unwrap();
    let pose = Pose::new(6.0, 6.0, 0.0);
    let clean = faulty_core(&world, pose, Faults::NONE);
    let mut bus = SimI2c::new(&clean);
    let own = range_cm(&clean, &mut bus, 2).unwrap();
    let neighbour = range_cm(&clean, &mut bus, 1).unwrap();
    assert!(own == 0 || own > neighbour, "transducer 2 alone: {own} cm, 1: {neighbour} cm");
    let faults = Faults { crosstalk: 1.0, ..Faults::NONE };
    let noisy = faulty_core(&world, pose, faults);
    let mut bus = SimI2c::new(&noisy);
    // Over many rangings transducer 2 hears its left neighbour (1) about half the time.
    let heard: Vec<u16> = (0..40).filter_map(|_| range_cm(&noisy, &mut bus, 2)).collect();
    assert!(heard.contains(&neighbour), "{heard:?}");
    assert!(heard.iter().all(|&cm| cm == own || cm == neighbour), "{heard:?}");
}

#[test]
fn a_surface_met_beyond_the_specular_limit_gives_no_echo() {
    // A wall along y = 8, the robot at (6, 6) facing 60° off its normal.
    let mut world = World::new(Vec2::new(12.0, 12.0)).unwrap();
    world
        .add_rect(Rect {
            corner: Vec2::new(0.0, 8.0),
            length_m: 12.0,
            width_m: 0.5,
            heading_rad: 0.0,
        })
        .unwrap();
    let sonar = SonarModel { rays_per_beam: 1, range_m: 6.0, ..SonarModel::default() };
    let pose = Pose::new(6.0, 6.0, 30f32.to_radians());
    let hit = world.ray_hit_at(Vec2::new(6.0, 6.0), pose.heading_rad, 10.0, When::START).unwrap();
    assert!((hit.cos_incidence - 60f32.to_radians().cos()).abs() < 1e-5, "{hit:?}");
    let plain = sonar.echo_m(&world, When::START, pose, 0, 6.0, None);
    assert!(plain.is_some());
    let off = Faults { specular_rad: 50f32.to_radians(), ..Faults::NONE };
    assert_eq!(sonar.echo_m(&world, When::START, pose, 0, 6.0, off.specular_cos()), None);
    let wide = Faults { specular_rad: 70f32.to_radians(), ..Faults::NONE };
    assert_eq!(sonar.echo_m(&world, When::START, pose, 0, 6.0, wide.specular_cos()), plain);
    // Head on, every limit returns the echo.
    let square = Pose::new(6.0, 6.0, 90f32.to_radians());
    assert!(sonar.echo_m(&world, When::START, square, 0, 6.0, off.specular_cos()).is_some());
}

#[test]
fn ghosts_are_shorter_than_the_truth_and_never_below_their_floor() {
    let world = testkit::wall_world(8.0);
    let faults = Faults { ghost: 1.0, ..Faults::NONE };
    let core = faulty_core(&world, Pose::new(6.0, 6.0, 0.0), faults);
    let mut bus = SimI2c::new(&core);
    let ghosts: Vec<u16> = (0..50).filter_map(|_| range_cm(&core, &mut bus, 0)).collect();
    let floor = (GHOST_MIN_M * 100.0) as u16;
    assert!(ghosts.iter().all(|&cm| (floor..=180).contains(&cm)), "{ghosts:?}");
    assert!(ghosts.iter().any(|&cm| cm < 120), "{ghosts:?}");
    // With no echo at all, a ghost appears within the reach.
    let open = World::new(Vec2::new(12.0, 12.0)).unwrap();
    let core = faulty_core(&open, Pose::new(6.0, 6.0, 0.0), faults);
    let mut bus = SimI2c::new(&core);
    assert!(range_cm(&core, &mut bus, 0).is_some_and(|cm| (floor..=300).contains(&cm)));
}

#[test]
fn faults_repeat_bit_for_bit_and_leave_the_sonar_noise_stream_alone() {
    // A thin post 1.5 m ahead of transducer 0, out of its neighbours' cones.
    let mut world = World::new(Vec2::new(12.0, 12.0)).unwrap();
    let post = Rect { corner: Vec2::new(7.7, 5.95), length_m: 0.1, width_m: 0.1, heading_rad: 0.0 };
    world.add_rect(post).unwrap();
    let noisy = SonarModel { noise_m: 0.05, ..SonarModel::default() };
    let readings = |faults: Faults| {
        let core = SimCore::new(&world, DiffDrive::default(), noisy, Pose::new(6.0, 6.0, 0.0), 9);
        let core = RefCell::new(core.with_faults(&faults, 100_000, 9));
        let mut bus = SimI2c::new(&core);
        (0..30).map(|_| range_cm(&core, &mut bus, 0)).collect::<Vec<_>>()
    };
    let ghosts = Faults { ghost: 0.3, ..Faults::NONE };
    assert_eq!(readings(ghosts), readings(ghosts));
    // Crosstalk from neighbours that see nothing changes nothing, and draws from its own
    // stream: the noise is as without it.
    let crosstalk = Faults { crosstalk: 0.5, ..Faults::NONE };
    assert_eq!(readings(crosstalk), readings(Faults::NONE));
}

#[test]
fn encoders_count_the_turned_travel_and_slip_is_lost_on_the_ground() {
    let room = World::new(Vec2::new(20.0, 20.0)).unwrap();
    let drive = |slip: f32| {
        let faults = Faults { wheel_slip: slip, ..Faults::NONE };
        let core = faulty_core(&room, Pose::new(2.0, 10.0, 0.0), faults);
        let mut dev = Devices::new(&core);
        let before = (dev.left_encoder.count().unwrap(), dev.right_encoder.count().unwrap());
        for (in1, in2) in
            [(&mut dev.left_in1, &mut dev.left_in2), (&mut dev.right_in1, &mut dev.right_in2)]
        {
            in1.set_high().unwrap();
            in2.set_low().unwrap();
        }
        dev.left_pwm.set_duty_cycle(MAX_DUTY / 2).unwrap();
        dev.right_pwm.set_duty_cycle(MAX_DUTY / 2).unwrap();
        core.borrow_mut().advance(2_000_000);
        let ticks = dev.left_encoder.count().unwrap().wrapping_sub(before.0);
        let moved = core.borrow().pose().position.x - 2.0;
        (f32::from(ticks) / ENCODER_TICKS_PER_M, moved, core.borrow().turned_m(Side::Left))
    };
    let (counted, moved, turned) = drive(0.0);
    assert!((counted - moved).abs() < 2e-3, "no slip: counted {counted}, moved {moved}");
    assert!((f64::from(counted) - turned).abs() < 2e-4);
    let (counted, moved, _) = drive(0.4);
    assert!(moved < 0.95 * counted, "slipping: moved {moved} of {counted} counted");
    assert!(moved > 0.55 * counted, "at most 40 % lost: moved {moved} of {counted}");
}

#[test]
fn the_encoder_counter_wraps_at_sixteen_bits() {
    let room = World::new(Vec2::new(20.0, 20.0)).unwrap();
    let core = faulty_core(&room, Pose::new(1.0, 10.0, 0.0), Faults::NONE);
    let mut dev = Devices::new(&core);
    dev.left_in1.set_low().unwrap();
    dev.left_in2.set_high().unwrap();
    dev.left_pwm.set_duty_cycle(MAX_DUTY).unwrap();
    core.borrow_mut().advance(1_000_000);
    // Backwards from 0: the counter reads near 65535 down.
    let count = dev.left_encoder.count().unwrap();
    assert!(count > 60_000, "{count}");
}

/// An encoder that counts what the test sets.
struct Counter(u16);
impl ErrorType for Counter {
    type Error = EncoderErrorKind;
}
impl Encoder for Counter {
    fn count(&mut self) -> Result<u16, EncoderErrorKind> {
        Ok(self.0)
    }
}

#[test]
fn a_drifting_encoder_counts_its_bias_per_tick_either_way() {
    let mut e = DriftingEncoder::new(Counter(100), 0.01);
    assert_eq!(e.count(), Ok(100));
    e.encoders_set(1100);
    assert_eq!(e.count(), Ok(1110), "1000 ticks forward and 10 more");
    e.encoders_set(100);
    assert_eq!(e.count(), Ok(120), "back again: the bias grows with the travel either way");
    let faults = Faults { odometry_drift_rad_per_m: 1f32.to_radians(), ..Faults::NONE };
    let (_, mut right) = DriftingEncoder::pair(Counter(0), Counter(0), &faults, 0.3);
    assert_eq!(right.count(), Ok(0));
    // 1 m of travel on both wheels: the right counts b/2·D m more, so the heading drifts D.
    right.encoders_set(ENCODER_TICKS_PER_M as u16);
    let extra = right.count().unwrap() as f32 - ENCODER_TICKS_PER_M;
    let expected = 0.15 * 1f32.to_radians() * ENCODER_TICKS_PER_M;
    assert!((extra - expected.floor()).abs() <= 1.0, "{extra} vs {expected}");
}

trait SetCount {
    fn encoders_set(&mut self, count: u16);
}
impl SetCount for DriftingEncoder<Counter> {
    fn encoders_set(&mut self, count: u16) {
        self.inner_mut().0 = count;
    }
}

#[test]
fn a_failing_motor_channel_refuses_every_write_from_its_time_and_stops_its_wheel() {
    let room = World::new(Vec2::new(20.0, 20.0)).unwrap();
    let core = faulty_core(&room, Pose::new(2.0, 10.0, 0.0), Faults::NONE);
    let clock = SimClock::new(&core);
    let mut pwm = FaultyPwm::new(SimPwm::new(&core, Side::Left), clock, Some(1_000_000));
    let mut in1 =
        FaultyPin::new(SimPin::new(&core, Side::Left, BridgePin::In1), clock, Some(1_000_000));
    assert!(pwm.set_duty_cycle(800).is_ok() && in1.set_high().is_ok(), "before its time");
    core.borrow_mut().advance(1_000_000);
    assert!(pwm.set_duty_cycle(800).is_err());
    assert_eq!(core.borrow().motor(Side::Left).duty, 0, "its output is off");
    assert!(in1.set_high().is_err());
    assert!(!core.borrow().motor(Side::Left).in1, "driven low");
    // Which channel fails is drawn from the seed, and repeats.
    let faults = Faults { motor_fault_us: Some(5), ..Faults::NONE };
    assert_eq!(MotorFault::of(&faults, 7), MotorFault::of(&faults, 7));
    let sides: Vec<Side> =
        (0..32).filter_map(|s| MotorFault::of(&faults, s)).map(|f| f.side).collect();
    assert!(sides.contains(&Side::Left) && sides.contains(&Side::Right));
    assert_eq!(MotorFault::of(&Faults::NONE, 7), None);
}

#[test]
fn the_world_changes_for_the_devices_with_the_attempt_and_its_seconds() {
    let mut world = testkit::wall_world(8.0);
    // A box 1 m in front of transducer 0 from second 5 of attempt 2 on.
    let timed = Presence { from_attempt: 2, from_s: 5.0, ..Presence::ALWAYS };
    world
        .add_rect_timed(
            Rect { corner: Vec2::new(7.2, 5.5), length_m: 0.2, width_m: 1.0, heading_rad: 0.0 },
            timed,
        )
        .unwrap();
    let core = faulty_core(&world, Pose::new(6.0, 6.0, 0.0), Faults::NONE);
    let mut bus = SimI2c::new(&core);
    assert_eq!(range_cm(&core, &mut bus, 0), Some(180));
    core.borrow_mut().advance(10_000_000);
    assert_eq!(range_cm(&core, &mut bus, 0), Some(180), "attempt 1: no box");
    core.borrow_mut().begin_attempt(Pose::new(6.0, 6.0, 0.0));
    assert_eq!(core.borrow().when().attempt, 2);
    assert_eq!(range_cm(&core, &mut bus, 0), Some(180), "attempt 2, before second 5");
    core.borrow_mut().advance(5_000_000);
    assert_eq!(range_cm(&core, &mut bus, 0), Some(100), "attempt 2, second 5: the box");
}

#[test]
fn driving_into_a_mover_is_a_collision() {
    let mut world = World::new(Vec2::new(12.0, 12.0)).unwrap();
    // A person standing 1 m ahead of the robot.
    world.add_mover(0.3, 0.0, &[Vec2::new(4.0, 6.0)]).unwrap();
    let core = faulty_core(&world, Pose::new(2.5, 6.0, 0.0), Faults::NONE);
    let mut dev = Devices::new(&core);
    for (in1, in2) in
        [(&mut dev.left_in1, &mut dev.left_in2), (&mut dev.right_in1, &mut dev.right_in2)]
    {
        in1.set_high().unwrap();
        in2.set_low().unwrap();
    }
    dev.left_pwm.set_duty_cycle(MAX_DUTY).unwrap();
    dev.right_pwm.set_duty_cycle(MAX_DUTY).unwrap();
    core.borrow_mut().advance(5_000_000);
    let c = core.borrow();
    assert_eq!(c.collisions(), 1);
    assert!(c.pose().position.x < 4.0 - 0.3 - 0.2 + 1e-3, "stopped at the person: {:?}", c.pose());
    // A mover walking: its position over the attempt's seconds, back and forth.
    let m = &world.movers()[0];
    assert_eq!(m.position_at(100.0), Vec2::new(4.0, 6.0), "speed 0 stands");
}
