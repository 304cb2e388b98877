//! The SRF08 ranger protocol of the simulated I2C bus, byte by byte.

use core::cell::RefCell;

use embedded_hal::i2c::{ErrorKind, I2c, NoAcknowledgeSource, Operation};
use firmware::geometry::Pose;
use hal_sim::devices::{Devices, SimCore, SimI2c};
use hal_sim::rng::Rng;
use hal_sim::sonar::{Measurement, SonarModel};
use hal_sim::testkit;
use hal_sim::world::World;

const NACK_ADDRESS: ErrorKind = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
const NACK_DATA: ErrorKind = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data);

/// A 12 m room with a wall whose face is x = 8; the robot at (6, 6) facing it, so
/// transducer 0's face (x = 6.2) is 1.8 m from the wall.
fn wall_world() -> World<'static> {
    testkit::wall_world(8.0)
}

fn core<'w>(world: &'w World<'static>, sonar: SonarModel) -> RefCell<SimCore<'w, 'static>> {
    testkit::core(world, sonar, Pose::new(6.0, 6.0, 0.0), 7)
}

fn read(
    bus: &mut SimI2c<'_, '_, '_>,
    address: u8,
    reg: u8,
    n: usize,
) -> Result<Vec<u8>, ErrorKind> {
    let mut buf = vec![0u8; n];
    bus.write_read(address, &[reg], &mut buf)?;
    Ok(buf)
}

#[test]
fn a_ranging_reads_ff_until_done_then_revision_light_and_centimetres() {
    let world = wall_world();
    let cell = core(&world, SonarModel::default());
    let mut bus = SimI2c::new(&cell);
    // Before any ranging: revision, light, no echo.
    assert_eq!(read(&mut bus, 0x70, 0x00, 4), Ok(vec![6, 0x80, 0x00, 0x00]));
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    for reg in 0..4 {
        assert_eq!(read(&mut bus, 0x70, reg, 1), Ok(vec![0xFF]), "reg {reg} while ranging");
    }
    cell.borrow_mut().advance(64_999);
    assert_eq!(read(&mut bus, 0x70, 0x00, 4), Ok(vec![0xFF; 4]), "1 µs before the end");
    cell.borrow_mut().advance(1);
    // 1.8 m = 180 cm = 0x00B4.
    assert_eq!(read(&mut bus, 0x70, 0x00, 1), Ok(vec![6]));
    assert_eq!(read(&mut bus, 0x70, 0x01, 1), Ok(vec![0x80]));
    assert_eq!(read(&mut bus, 0x70, 0x02, 2), Ok(vec![0x00, 0xB4]));
    // Auto-increment from register 0; further echo registers read 0.
    assert_eq!(read(&mut bus, 0x70, 0x00, 6), Ok(vec![6, 0x80, 0x00, 0xB4, 0, 0]));
    // The same bytes through an explicit transaction.
    let mut hi_lo = [0u8; 2];
    bus.transaction(0x70, &mut [Operation::Write(&[0x02]), Operation::Read(&mut hi_lo)]).unwrap();
    assert_eq!(hi_lo, [0x00, 0xB4]);
    // A plain read continues from the pointer (register 4 now).
    let mut b = [0u8; 1];
    bus.read(0x70, &mut b).unwrap();
    assert_eq!(b, [0]);
}

#[test]
fn each_transducer_has_its_own_address_and_absent_ones_nack() {
    let world = wall_world();
    let cell = core(&world, SonarModel { count: 4, ..SonarModel::default() });
    let mut bus = SimI2c::new(&cell);
    for address in 0x70..0x74 {
        assert_eq!(bus.write(address, &[0x00, 0x51]), Ok(()), "{address:#x}");
    }
    for address in [0x00, 0x6F, 0x74, 0x7F, 0x7F] {
        assert_eq!(bus.write(address, &[0x00, 0x51]), Err(NACK_ADDRESS), "{address:#x}");
        assert_eq!(read(&mut bus, address, 0, 1), Err(NACK_ADDRESS));
    }
    cell.borrow_mut().set_ranger_present(2, false);
    assert_eq!(bus.write(0x72, &[]), Err(NACK_ADDRESS), "a disconnected ranger");
    assert_eq!(bus.write(0x71, &[]), Ok(()), "an address-only probe of a present one");
    cell.borrow_mut().advance(65_000);
    // Transducer 0 faces the wall, 2 faces away (5.8 m to the far wall: no echo).
    assert_eq!(read(&mut bus, 0x70, 2, 2), Ok(vec![0x00, 0xB4]));
    cell.borrow_mut().set_ranger_present(2, true);
    assert_eq!(read(&mut bus, 0x72, 2, 2), Ok(vec![0, 0]));
}

#[test]
fn the_range_register_limits_the_reach_and_gain_is_accepted() {
    let world = wall_world();
    let cell = core(&world, SonarModel::default());
    let mut bus = SimI2c::new(&cell);
    // (41 + 1) × 43 mm = 1.806 m reaches the wall at 1.8 m; (40 + 1) × 43 = 1.763 m does not.
    for (range_reg, want) in [(41u8, [0x00, 0xB4]), (40, [0, 0]), (255, [0x00, 0xB4])] {
        bus.write(0x70, &[0x01, 0x10]).unwrap();
        bus.write(0x70, &[0x02, range_reg]).unwrap();
        bus.write(0x70, &[0x00, 0x51]).unwrap();
        cell.borrow_mut().advance(65_000);
        assert_eq!(read(&mut bus, 0x70, 2, 2), Ok(want.to_vec()), "range register {range_reg}");
    }
    // Gain and range in one write starting at register 1.
    bus.write(0x70, &[0x01, 0x1F, 40]).unwrap();
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    cell.borrow_mut().advance(65_000);
    assert_eq!(read(&mut bus, 0x70, 2, 2), Ok(vec![0, 0]));
}

#[test]
fn the_model_range_caps_the_reach() {
    let world = wall_world();
    let cell = core(&world, SonarModel { range_m: 1.5, ..SonarModel::default() });
    let mut bus = SimI2c::new(&cell);
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    cell.borrow_mut().advance(65_000);
    assert_eq!(read(&mut bus, 0x70, 2, 2), Ok(vec![0, 0]), "no echo, not an obstacle at ε");
}

#[test]
fn inches_and_microseconds_commands_use_their_units() {
    let world = wall_world();
    let cell = core(&world, SonarModel::default());
    let mut bus = SimI2c::new(&cell);
    // 1.8 m = 70.87 in → 71; round trip 3.6 m at 343 m/s = 10496 µs = 0x2900.
    for (cmd, want) in [(0x50u8, 71u16), (0x52, 10_496)] {
        bus.write(0x70, &[0x00, cmd]).unwrap();
        cell.borrow_mut().advance(65_000);
        let b = read(&mut bus, 0x70, 2, 2).unwrap();
        assert_eq!(u16::from_be_bytes([b[0], b[1]]), want, "command {cmd:#x}");
    }
    // An unknown command starts nothing.
    bus.write(0x70, &[0x00, 0x99]).unwrap();
    assert_eq!(read(&mut bus, 0x70, 0, 1), Ok(vec![6]));
}

#[test]
fn writes_while_ranging_are_ignored() {
    let world = wall_world();
    let cell = core(&world, SonarModel::default());
    let mut bus = SimI2c::new(&cell);
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    cell.borrow_mut().advance(10_000);
    bus.write(0x70, &[0x02, 0]).unwrap(); // would cut the reach to 43 mm
    bus.write(0x70, &[0x00, 0x51]).unwrap(); // would restart the ranging
    cell.borrow_mut().advance(55_000);
    assert_eq!(read(&mut bus, 0x70, 2, 2), Ok(vec![0x00, 0xB4]));
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    cell.borrow_mut().advance(65_000);
    assert_eq!(read(&mut bus, 0x70, 2, 2), Ok(vec![0x00, 0xB4]), "the reach was not changed");
}

#[test]
fn the_echo_is_taken_at_the_pose_when_ranging_started() {
    let world = wall_world();
    let cell = core(&world, SonarModel::default());
    let mut dev = Devices::new(&cell);
    // Drive toward the wall at full speed during the ranging.
    {
        use embedded_hal::digital::OutputPin;
        use embedded_hal::pwm::SetDutyCycle;
        dev.left_in1.set_high().unwrap();
        dev.right_in1.set_high().unwrap();
        dev.left_pwm.set_duty_cycle(1000).unwrap();
        dev.right_pwm.set_duty_cycle(1000).unwrap();
    }
    cell.borrow_mut().advance(1_000_000);
    let x0 = cell.borrow().pose().position.x;
    dev.i2c.write(0x70, &[0x00, 0x51]).unwrap();
    cell.borrow_mut().advance(65_000);
    assert!(cell.borrow().pose().position.x > x0 + 0.03, "the robot moved meanwhile");
    let b = read(&mut dev.i2c, 0x70, 2, 2).unwrap();
    let want = libm::roundf((8.0 - (x0 + 0.2)) * 100.0) as u16;
    assert_eq!(u16::from_be_bytes([b[0], b[1]]), want);
}

#[test]
fn a_dropout_reads_nack_on_data_until_the_next_ranging() {
    let world = wall_world();
    let cell = core(&world, SonarModel { dropout: 1.0, ..SonarModel::default() });
    let mut bus = SimI2c::new(&cell);
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    assert_eq!(read(&mut bus, 0x70, 0, 1), Ok(vec![0xFF]), "still 0xFF while ranging");
    cell.borrow_mut().advance(65_000);
    for reg in 0..4 {
        assert_eq!(read(&mut bus, 0x70, reg, 1), Err(NACK_DATA), "reg {reg}");
    }
    // The address still ACKs, and a new ranging starts.
    assert_eq!(bus.write(0x70, &[0x00, 0x51]), Ok(()));
    assert_eq!(read(&mut bus, 0x70, 0, 1), Ok(vec![0xFF]));
}

#[test]
fn contact_reads_as_an_echo_of_one_centimetre_never_as_none() {
    let world = wall_world();
    // The face touches the wall.
    let cell = testkit::core(&world, SonarModel::default(), Pose::new(7.8, 6.0, 0.0), 1);
    let mut bus = SimI2c::new(&cell);
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    cell.borrow_mut().advance(65_000);
    assert_eq!(read(&mut bus, 0x70, 2, 2), Ok(vec![0, 1]));
}

#[test]
fn a_borrowed_core_makes_the_bus_fail_instead_of_panicking() {
    let world = wall_world();
    let cell = core(&world, SonarModel::default());
    let mut bus = SimI2c::new(&cell);
    let held = cell.borrow_mut();
    assert_eq!(bus.write(0x70, &[0x00, 0x51]), Err(ErrorKind::Other));
    drop(held);
    assert_eq!(bus.write(0x70, &[0x00, 0x51]), Ok(()));
}

#[test]
fn a_ring_fired_at_once_reads_what_the_model_measures_in_command_order() {
    // The bus only draws the randomness; the ray casting happens in `advance`, for the pose
    // at the command. The results are the model's `measure`, drawn in command order.
    let world = wall_world();
    let sonar = SonarModel { noise_m: 0.05, dropout: 0.3, ..SonarModel::default() };
    let cell = core(&world, sonar);
    let mut bus = SimI2c::new(&cell);
    let start = cell.borrow().pose();
    for k in 0..16u8 {
        bus.write(0x70 + k, &[0x00, 0x51]).unwrap();
    }
    cell.borrow_mut().advance(65_000);
    let mut rng = Rng::new(7);
    let mut dropped = 0;
    for k in 0..16u8 {
        let got = read(&mut bus, 0x70 + k, 2, 2).map(|b| u16::from_be_bytes([b[0], b[1]]));
        let reach = (255.0 + 1.0) * 0.043;
        let want = match sonar.measure(&world, start, usize::from(k), reach, &mut rng) {
            Measurement::Dropped => Err(NACK_DATA),
            Measurement::NoEcho => Ok(0),
            Measurement::Echo(d) => Ok(libm::roundf(d * 100.0).max(1.0) as u16),
        };
        dropped += usize::from(want.is_err());
        assert_eq!(got, want, "transducer {k}");
    }
    assert!(dropped > 0 && dropped < 16, "both outcomes were exercised: {dropped} lost");
}

#[test]
fn a_ranging_with_no_time_to_wait_is_measured_on_the_read() {
    // No `advance` between the command and the read: the read measures it itself.
    let world = wall_world();
    let cell = core(&world, SonarModel { ranging_time_us: 0, ..SonarModel::default() });
    let mut bus = SimI2c::new(&cell);
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    let mut b = [0u8; 4];
    bus.read(0x70, &mut b).unwrap();
    assert_eq!(b, [6, 0x80, 0x00, 0xB4]);
}

#[test]
fn a_new_attempt_cancels_rangings_not_measured_yet() {
    let world = wall_world();
    let cell = core(&world, SonarModel::default());
    let mut bus = SimI2c::new(&cell);
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    cell.borrow_mut().reset_pose(Pose::new(3.0, 6.0, 0.0));
    cell.borrow_mut().advance(65_000);
    assert_eq!(read(&mut bus, 0x70, 2, 2), Ok(vec![0x00, 0x00]), "idle: no echo");
    bus.write(0x70, &[0x00, 0x51]).unwrap();
    cell.borrow_mut().advance(65_000);
    // Transducer face at x = 3.2, the wall at 8: 4.8 m, past the model's 3 m: no echo.
    assert_eq!(read(&mut bus, 0x70, 2, 2), Ok(vec![0x00, 0x00]));
}
