//! The firmware's drivers over the simulated devices: what [`super::Simulation`] hands the
//! firmware as its [`Hardware`].
//!
//! Where it sits: between [`crate::devices`] (the buses, pins and encoders, each wrapped in
//! its fault middleware of [`crate::faults`]) and the firmware's control loop. The real SRF08
//! driver ([`SonarRing`]) runs over [`FaultyI2c`] around [`SimI2c`], two real [`HBridge`]
//! drivers over [`FaultyPwm`] + [`FaultyPin`] around [`SimPwm`] + [`SimPin`] pair into the
//! firmware's [`MotorDrive`], and the firmware's [`Odometry`] reads the two [`SimEncoder`]s
//! through [`DriftingEncoder`]: the firmware knows its pose only from its wheels.
//! [`hardware`] builds them with the sonar ring configured, the motors in their safe state
//! and the odometry at the start pose. ([`TruePose`], the simulator's own pose as a pose
//! source, is kept for tests that want perfect localisation.)

use core::cell::RefCell;

use firmware::config::{Config, MAX_SONARS};
use firmware::control::{Hardware, MotorDrive, Odometry, OdometryConfig, PoseSource, Ranger};
use firmware::drivers::motor::{DiffDriveMotors, HBridge};
use firmware::drivers::sonar::{Reading, SonarConfig, SonarRing};
use firmware::geometry::Pose;

use super::SimError;
use crate::devices::{
    BridgePin, ENCODER_TICKS_PER_M, Side, SimClock, SimCore, SimEncoder, SimI2c, SimPin, SimPwm,
};
use crate::faults::{DriftingEncoder, Faults, FaultyI2c, FaultyPin, FaultyPwm, MotorFault};

/// The true pose from the simulator, as the firmware's [`PoseSource`] (perfect localisation).
#[derive(Debug)]
pub struct TruePose<'a, 'w, 'm> {
    core: &'a RefCell<SimCore<'w, 'm>>,
    last: Pose,
}

impl<'a, 'w, 'm> TruePose<'a, 'w, 'm> {
    /// The pose of the robot in `core`.
    pub fn new(core: &'a RefCell<SimCore<'w, 'm>>) -> Self {
        let last = core.try_borrow().map(|c| c.pose()).unwrap_or(Pose::new(0.0, 0.0, 0.0));
        Self { core, last }
    }
}

impl PoseSource for TruePose<'_, '_, '_> {
    fn pose(&mut self) -> Pose {
        if let Ok(c) = self.core.try_borrow() {
            self.last = c.pose();
        }
        self.last
    }
}

/// The simulated I2C bus with its faults (dead and stuck transducers, timeouts).
pub type SimBus<'a, 'w, 'm> = FaultyI2c<SimI2c<'a, 'w, 'm>>;

/// The SRF08 driver for the simulated bus, sized for the largest ring.
pub type SimRing<'a, 'w, 'm> = SonarRing<SimBus<'a, 'w, 'm>, MAX_SONARS>;

/// The ring as the firmware's [`Ranger`]. A full ring of [`MAX_SONARS`] goes through the
/// firmware's own adapter; a smaller ring (the driver's size is a const generic) is fired and
/// polled transducer by transducer through the same driver, with the same groups
/// (`k % groups`) and the same rule: a fault or a reading not ready is `Invalid`.
#[derive(Debug)]
pub struct SimRanger<'a, 'w, 'm> {
    ring: SimRing<'a, 'w, 'm>,
    count: usize,
    groups: usize,
}

impl<'a, 'w, 'm> SimRanger<'a, 'w, 'm> {
    fn members(&self, group: usize) -> impl Iterator<Item = usize> + use<> {
        let start = if group < self.groups { group } else { self.count };
        (start..self.count).step_by(self.groups.max(1))
    }

    fn is_full(&self) -> bool {
        self.count == MAX_SONARS && self.ring.groups() == self.groups
    }

    /// The driver (fault counts, configuration).
    pub fn ring(&self) -> &SimRing<'a, 'w, 'm> {
        &self.ring
    }
}

impl Ranger for SimRanger<'_, '_, '_> {
    fn groups(&self) -> usize {
        self.groups
    }

    fn fire(&mut self, group: usize) {
        if self.is_full() {
            Ranger::fire(&mut self.ring, group);
            return;
        }
        for k in self.members(group) {
            let _ = self.ring.start_ranging(k);
        }
    }

    fn collect(&mut self, group: usize, out: &mut [Reading]) {
        if self.is_full() {
            Ranger::collect(&mut self.ring, group, out);
            return;
        }
        out.fill(Reading::Invalid);
        for (slot, k) in out.iter_mut().zip(self.members(group)) {
            *slot = match self.ring.poll(k) {
                Ok(Some(r)) => r,
                _ => Reading::Invalid,
            };
        }
    }
}

/// One simulated H-bridge channel, with the motor fault's middleware on its parts.
pub type SimBridge<'a, 'w, 'm> = HBridge<
    FaultyPwm<SimPwm<'a, 'w, 'm>, SimClock<'a, 'w, 'm>>,
    FaultyPin<SimPin<'a, 'w, 'm>, SimClock<'a, 'w, 'm>>,
    FaultyPin<SimPin<'a, 'w, 'm>, SimClock<'a, 'w, 'm>>,
>;

/// The simulated wheels as the firmware's [`firmware::control::Drive`].
pub type SimDrive<'a, 'w, 'm> = MotorDrive<SimBridge<'a, 'w, 'm>, SimBridge<'a, 'w, 'm>>;

/// One simulated wheel encoder, with the odometry drift's middleware.
pub type SimWheelEncoder<'a, 'w, 'm> = DriftingEncoder<SimEncoder<'a, 'w, 'm>>;

/// The firmware's odometry over the simulated encoders.
pub type SimOdometry<'a, 'w, 'm> =
    Odometry<SimWheelEncoder<'a, 'w, 'm>, SimWheelEncoder<'a, 'w, 'm>>;

/// The firmware's view of the simulated robot.
pub type SimHardware<'a, 'w, 'm> =
    Hardware<SimRanger<'a, 'w, 'm>, SimDrive<'a, 'w, 'm>, SimOdometry<'a, 'w, 'm>>;

/// The drivers for `cfg` over `core`'s devices, with the middleware of `faults` (seeded from
/// `seed`): the sonar ring configured for its range and groups, the motors in their safe
/// state (stopped), the odometry at `start`.
///
/// # Errors
/// [`SimError::Sonar`] if no transducer answers, [`SimError::Motor`] if a channel refuses its
/// safe state, [`SimError::Odometry`] if the odometry refuses the wheel geometry.
pub fn hardware<'a, 'w, 'm>(
    core: &'a RefCell<SimCore<'w, 'm>>,
    cfg: &Config,
    faults: &Faults,
    seed: u64,
    start: Pose,
) -> Result<SimHardware<'a, 'w, 'm>, SimError> {
    let ring_cfg = SonarConfig {
        max_range_m: cfg.sonar_range_m,
        groups: cfg.sonar_groups,
        ..SonarConfig::default()
    };
    let bus = FaultyI2c::new(SimI2c::new(core), faults, seed);
    let ring = SimRing::new(bus, ring_cfg).map_err(|_| SimError::Sonar)?;
    let motor_fault = MotorFault::of(faults, seed);
    let bridge = |side| {
        let fails = MotorFault::for_side(motor_fault, side);
        let clock = SimClock::new(core);
        HBridge::new(
            FaultyPwm::new(SimPwm::new(core, side), clock, fails),
            FaultyPin::new(SimPin::new(core, side, BridgePin::In1), clock, fails),
            FaultyPin::new(SimPin::new(core, side, BridgePin::In2), clock, fails),
        )
        .map_err(|_| SimError::Motor)
    };
    let motors = DiffDriveMotors::new(bridge(Side::Left)?, bridge(Side::Right)?);
    let (left, right) = DriftingEncoder::pair(
        SimEncoder::new(core, Side::Left),
        SimEncoder::new(core, Side::Right),
        faults,
        cfg.wheel_base_m,
    );
    let odometry_cfg =
        OdometryConfig { ticks_per_m: ENCODER_TICKS_PER_M, wheel_base_m: cfg.wheel_base_m };
    let pose = Odometry::new(left, right, odometry_cfg, start).map_err(SimError::Odometry)?;
    Ok(Hardware {
        ranger: SimRanger { ring, count: cfg.sonar_count, groups: cfg.sonar_groups },
        drive: MotorDrive::new(motors, cfg.max_wheel_speed_mps),
        pose,
    })
}
