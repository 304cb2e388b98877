//! SRF08-class I2C ultrasonic ranger driver: a ring of up to [`MAX_SONARS`] transducers on one bus.
//!
//! Where it sits (DESIGN.md, "Data through one control cycle"): this is the first box, the
//! `SonarRing` that turns bus transactions into ranges in metres per transducer; `sensing`
//! turns a sweep of those [`Reading`]s into the flags S_k of the paper's Step 1.
//!
//! # Protocol
//!
//! Transducer `i` (`i < N ≤ 16`) answers at 7-bit address `0x70 + i`.
//!
//! | what                     | bus transaction                               |
//! |--------------------------|-----------------------------------------------|
//! | set max gain (init)      | `write(addr, [0x01, gain])`                   |
//! | set max range (init)     | `write(addr, [0x02, range_reg])`, range = (range_reg + 1) × 43 mm |
//! | start ranging in cm      | `write(addr, [0x00, 0x51])`                   |
//! | poll: finished?          | `write_read(addr, [0x00], 1 byte)`: 0xFF while ranging, else the software revision |
//! | read the first echo      | `write_read(addr, [0x02], 2 bytes)`: high, low byte in cm; 0 = no echo |
//!
//! Ranging takes up to [`MAX_RANGING_TIME_US`]. Nothing here waits: [`SonarRing::start_ranging`]
//! fires one transducer and [`SonarRing::poll`] asks whether it is done, so a control cycle
//! never blocks. [`SonarRing::start_group`] / [`SonarRing::collect_group`] do the same for a
//! firing group of the schedule (below).
//!
//! # Firing schedule
//!
//! With `G = config.groups`, group `g` is `{ i < N : i mod G = g }`: for 16 transducers and 4
//! groups, {0, 4, 8, 12}, {1, 5, 9, 13}, {2, 6, 10, 14}, {3, 7, 11, 15}. [`SonarConfig::validate`]
//! refuses a `G` that would put two ring neighbours (`i`, `i + 1 mod N`) in one group, so
//! neighbours always fire apart and do not hear each other's ping.
//!
//! # Faults are readings, not errors
//!
//! A bus fault on one transducer (a NACK because it is absent, a NACK on data, any other bus
//! error) makes *that* transducer's reading [`Reading::Invalid`]: it is logged with
//! `log::warn!`, counted in [`SonarRing::fault_count`], and the transducer is configured
//! again (gain, range) before its next ranging, in case it was reset. A result that cannot be
//! a range (above the SRF08's 11 m) is also `Invalid`, never an obstacle. The only errors
//! are [`Error::InvalidInput`] (a bad index or group, or polling a transducer that is not
//! ranging), and from [`SonarRing::new`] [`Error::Config`] (the bad field) and [`Error::I2c`]
//! when *no* transducer answers; [`SonarErrorKind`] is their `Copy` summary.
//!
//! # No-panic contract
//!
//! No function here panics or allocates; per-transducer state lives in a `[_; N]` reached only
//! through `get`/iterators, and every loop is bounded by `N ≤ MAX_SONARS`.

use core::fmt;
use core::iter::StepBy;
use core::ops::Range;

use embedded_hal::i2c::{self, Error as _, I2c};

use crate::config::MAX_SONARS;
use crate::validate::{positive, require};

/// Longest time one ranging can take on an SRF08, in microseconds; collect no sooner.
pub const MAX_RANGING_TIME_US: u32 = 65_000;

/// Datasheet constants of the SRF08 (Devantech), in one place.
mod register {
    /// 7-bit address of transducer 0; transducer `i` is at `BASE_ADDRESS + i`.
    pub const BASE_ADDRESS: u8 = 0x70;
    /// Command register (write) / software revision (read; 0xFF while ranging).
    pub const COMMAND: u8 = 0x00;
    /// Max gain register (write).
    pub const MAX_GAIN: u8 = 0x01;
    /// Range register (write); also the first echo's high byte (read).
    pub const RANGE: u8 = 0x02;
    /// First echo, high byte then low byte (read).
    pub const FIRST_ECHO_HIGH: u8 = 0x02;
    /// Command: start ranging, result in centimetres.
    pub const RANGE_CM: u8 = 0x51;
    /// What every register reads while ranging is in progress.
    pub const BUSY: u8 = 0xFF;
    /// Largest max gain register value (gain 1025, the power-on default).
    pub const MAX_GAIN_VALUE: u8 = 31;
    /// Range register step: max range = (range_reg + 1) × this, in millimetres.
    pub const RANGE_STEP_MM: u32 = 43;
    /// Largest range register value (255: 11 008 mm, the power-on default).
    pub const MAX_RANGE_REGISTER: u8 = 255;
    /// Longest range the device can report, in centimetres ((255 + 1) × 43 mm, rounded up).
    pub const MAX_ECHO_CM: u16 = 1101;
}

/// Largest maximum range ε the SRF08 can be set to, in metres ((255 + 1) × 43 mm).
pub const MAX_CONFIGURABLE_RANGE_M: f32 = 11.008;

/// One transducer's result: a range, no echo within the maximum range, or unusable.
///
/// ```
/// use firmware::drivers::sonar::Reading;
///
/// assert_eq!(Reading::Range(1.5).range_m(), Some(1.5));
/// // A bus fault gives no range at all, never a made-up obstacle:
/// assert_eq!(Reading::Invalid.range_m(), None);
/// assert_eq!(Reading::NoEcho.range_m(), None);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// First echo at this range, in metres (as reported; may exceed ε by < 43 mm).
    Range(f32),
    /// Ranging finished without an echo within the configured maximum range.
    NoEcho,
    /// The transducer faulted (bus error, NACK, impossible value): nothing is known.
    Invalid,
}

impl Reading {
    /// The range in metres, if this reading is one.
    #[must_use]
    pub fn range_m(self) -> Option<f32> {
        match self {
            Reading::Range(m) => Some(m),
            Reading::NoEcho | Reading::Invalid => None,
        }
    }
}

/// Configuration of the ring: maximum range, gain and firing groups, with defaults.
///
/// ```
/// use firmware::drivers::sonar::{SonarConfig, SonarConfigError};
///
/// assert_eq!(SonarConfig::default().validate(16), Ok(()));
/// // 3 groups on 16 transducers would fire neighbours 15 and 0 together:
/// let bad = SonarConfig { groups: 3, ..SonarConfig::default() };
/// assert_eq!(bad.validate(16), Err(SonarConfigError::Groups));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SonarConfig {
    /// Maximum range ε in metres, in (0, 11.008]; default 3.0 (the paper's sonar). The range
    /// register is set to the smallest step covering it: 3 m → register 69 → 3.010 m.
    pub max_range_m: f32,
    /// SRF08 max gain register value, 0..=31; default 31 (gain 1025, the power-on value).
    pub max_gain: u8,
    /// Number of firing groups G, 1..=N, with no two ring neighbours in one group; default 4.
    pub groups: usize,
}

impl Default for SonarConfig {
    fn default() -> Self {
        Self { max_range_m: 3.0, max_gain: register::MAX_GAIN_VALUE, groups: 4 }
    }
}

/// The field of a [`SonarConfig`] that is out of range.
///
/// ```
/// use firmware::drivers::sonar::{SonarConfig, SonarConfigError};
///
/// let bad = SonarConfig { max_range_m: f32::NAN, ..SonarConfig::default() };
/// let err = bad.validate(16).unwrap_err();
/// assert_eq!(err, SonarConfigError::MaxRange);
/// assert!(err.to_string().starts_with("sonar max_range_m"));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SonarConfigError {
    /// `max_range_m` is not finite or not in (0, 11.008] m.
    MaxRange,
    /// `max_gain` is above 31.
    MaxGain,
    /// `groups` is 0, above the ring size, or puts two ring neighbours in one group.
    Groups,
    /// The ring size is 0 or above [`MAX_SONARS`].
    Count,
}

impl fmt::Display for SonarConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SonarConfigError::MaxRange => "sonar max_range_m: must be finite and in (0, 11.008] m",
            SonarConfigError::MaxGain => "sonar max_gain: must be in 0..=31",
            SonarConfigError::Groups => {
                "sonar groups: must be in 1..=count with no two neighbours in one group"
            }
            SonarConfigError::Count => "sonar count: must be in 1..=16",
        })
    }
}

impl core::error::Error for SonarConfigError {}

impl SonarConfig {
    /// Checks the ring size `count`, then every field in declaration order; the error names
    /// the first bad one.
    ///
    /// # Errors
    ///
    /// [`SonarConfigError::Count`] if `count` is 0 or above [`MAX_SONARS`];
    /// [`SonarConfigError::MaxRange`], [`SonarConfigError::MaxGain`] or
    /// [`SonarConfigError::Groups`] for that field (see each variant).
    pub fn validate(&self, count: usize) -> Result<(), SonarConfigError> {
        use SonarConfigError as E;
        require((1..=MAX_SONARS).contains(&count), E::Count)?;
        require(
            positive(self.max_range_m) && self.max_range_m <= MAX_CONFIGURABLE_RANGE_M,
            E::MaxRange,
        )?;
        require(self.max_gain <= register::MAX_GAIN_VALUE, E::MaxGain)?;
        require(groups_separate_neighbours(count, self.groups), E::Groups)?;
        Ok(())
    }

    /// The range register value for `max_range_m`: the smallest `r` with (r + 1) × 43 mm ≥ ε.
    fn range_register(&self) -> u8 {
        // Whole millimetres first, so 4.3 m gives exactly register 99 and not 100.
        let range_mm = libm::roundf(self.max_range_m * 1000.0) as u32;
        let steps = range_mm.div_ceil(register::RANGE_STEP_MM).saturating_sub(1);
        u8::try_from(steps).unwrap_or(register::MAX_RANGE_REGISTER)
    }
}

/// Whether `groups` firing groups (`i mod groups`) keep every two ring neighbours apart.
///
/// Members of one group differ by multiples of `groups`, so neighbours share a group exactly
/// when `groups` is 1 or divides `count − 1` (the wrap-around pair `count − 1`, 0).
fn groups_separate_neighbours(count: usize, groups: usize) -> bool {
    if groups == 0 || groups > count {
        return false;
    }
    // One transducer has no neighbour; otherwise a step of `groups` must never be ±1 mod N.
    count == 1 || (groups >= 2 && (count - 1) % groups != 0)
}

/// Indices `group, group + groups, …` below `count`; empty if `group ≥ groups`.
fn group_indices(count: usize, groups: usize, group: usize) -> StepBy<Range<usize>> {
    let start = if group < groups { group } else { count };
    // groups ≥ 1 after validation; max(1) keeps step_by's no-zero contract regardless.
    (start..count).step_by(groups.max(1))
}

/// The ring driver's error, generic over the bus error `E`.
///
/// ```
/// use embedded_hal_mock::eh1::i2c::Mock;
/// use firmware::drivers::sonar::{Error, SonarConfig, SonarConfigError, SonarRing};
///
/// let mut bus = Mock::new(&[]);
/// let bad = SonarConfig { max_gain: 32, ..SonarConfig::default() };
/// // A bad config is refused before any bus traffic, naming the field.
/// let err = SonarRing::<_, 16>::new(bus.clone(), bad).unwrap_err();
/// assert_eq!(err, Error::Config(SonarConfigError::MaxGain));
/// assert_eq!(err.to_string(), "invalid sonar config: sonar max_gain: must be in 0..=31");
/// bus.done();
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Error<E> {
    /// The bus failed for every transducer at [`SonarRing::new`]: the ring is not there.
    I2c(E),
    /// [`SonarRing::new`] refused the configuration (names the field).
    Config(SonarConfigError),
    /// A transducer index or group out of range, or a poll with nothing started.
    InvalidInput,
}

impl<E> fmt::Display for Error<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::I2c(_) => f.write_str("I2C bus error: no sonar transducer answered"),
            Error::Config(e) => write!(f, "invalid sonar config: {e}"),
            Error::InvalidInput => f.write_str("invalid input to the sonar driver"),
        }
    }
}

impl<E: core::error::Error + 'static> core::error::Error for Error<E> {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Error::I2c(e) => Some(e),
            Error::Config(e) => Some(e),
            Error::InvalidInput => None,
        }
    }
}

impl<E> From<SonarConfigError> for Error<E> {
    fn from(e: SonarConfigError) -> Self {
        Error::Config(e)
    }
}

/// A `Copy` summary of an [`Error`] over an embedded-hal bus: the bus error's kind, the bad
/// config field, or bad input. What the control loop's
/// [`Error::Sonar`](crate::error::Error::Sonar) keeps of a sonar fault.
///
/// ```
/// use embedded_hal::i2c::ErrorKind;
/// use firmware::drivers::sonar::{Error, SonarErrorKind};
///
/// let e: Error<ErrorKind> = Error::I2c(ErrorKind::Bus);
/// assert_eq!(SonarErrorKind::from(e), SonarErrorKind::I2c(ErrorKind::Bus));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SonarErrorKind {
    /// The bus failed for every transducer: the ring is not there.
    I2c(i2c::ErrorKind),
    /// The configuration was refused.
    Config(SonarConfigError),
    /// A transducer index or group out of range, or a poll with nothing started.
    InvalidInput,
}

impl<E: i2c::Error> From<Error<E>> for SonarErrorKind {
    fn from(e: Error<E>) -> Self {
        match e {
            Error::I2c(e) => Self::I2c(e.kind()),
            Error::Config(e) => Self::Config(e),
            Error::InvalidInput => Self::InvalidInput,
        }
    }
}

impl fmt::Display for SonarErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::I2c(k) => write!(f, "I2C bus error ({k}): no sonar transducer answered"),
            Self::Config(e) => write!(f, "invalid sonar config: {e}"),
            Self::InvalidInput => f.write_str("invalid input to the sonar driver"),
        }
    }
}

impl core::error::Error for SonarErrorKind {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Config(e) => Some(e),
            Self::I2c(_) | Self::InvalidInput => None,
        }
    }
}

/// Where one transducer is in its measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Nothing started since the last result was collected.
    Idle,
    /// Ranging command accepted; the result is not collected yet.
    Ranging,
    /// The last start (or configure) failed on the bus: the next poll reports `Invalid`.
    Faulted,
}

/// Driver-side state of one transducer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Transducer {
    /// Gain and range registers written since power-up or the last fault.
    configured: bool,
    /// Measurement state.
    phase: Phase,
}

/// The readings of one firing group: each member's index and result (`None`: not ready yet).
///
/// ```
/// use firmware::drivers::sonar::GroupReadings;
///
/// let empty = GroupReadings::default();
/// assert_eq!(empty.iter().count(), 0);
/// // Nothing was collected, so there is no reading for transducer 0:
/// assert_eq!(empty.get(0), None);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupReadings {
    /// Members in ascending index order, `len` of them used.
    members: [(usize, Option<Reading>); MAX_SONARS],
    /// How many entries of `members` are in use.
    len: usize,
}

impl Default for GroupReadings {
    fn default() -> Self {
        Self { members: [(0, None); MAX_SONARS], len: 0 }
    }
}

impl GroupReadings {
    /// Each member's transducer index and result, `None` while it is still ranging.
    pub fn iter(&self) -> impl Iterator<Item = (usize, Option<Reading>)> + '_ {
        self.members.iter().take(self.len).copied()
    }

    /// The result of transducer `index`: `None` if it is not a member, `Some(None)` if not ready.
    #[must_use]
    pub fn get(&self, index: usize) -> Option<Option<Reading>> {
        self.iter().find(|&(i, _)| i == index).map(|(_, r)| r)
    }

    /// Whether every member has a result (none still ranging).
    #[must_use]
    pub fn is_complete(&self) -> bool {
        self.iter().all(|(_, r)| r.is_some())
    }
}

/// A ring of `N` SRF08-class rangers on one I2C bus, which it owns; `1 ≤ N ≤ MAX_SONARS`.
///
/// `N` is a const generic, checked at compile time. Pass `&mut bus` instead of the bus to
/// keep it (embedded-hal's blanket impl); otherwise [`SonarRing::release`] gives it back.
///
/// ```
/// use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
/// use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
/// use firmware::drivers::sonar::{Reading, SonarConfig, SonarRing};
///
/// let nack = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
/// let mut bus = Mock::new(&[
///     // init: transducer 0 answers, transducer 1 is absent
///     T::write(0x70, vec![0x01, 31]),
///     T::write(0x70, vec![0x02, 69]),
///     T::write(0x71, vec![0x01, 31]).with_error(nack),
///     // ranging: 0 sees an echo at 123 cm; 1 still does not answer
///     T::write(0x70, vec![0x00, 0x51]),
///     T::write(0x71, vec![0x01, 31]).with_error(nack),
///     T::write_read(0x70, vec![0x00], vec![0x0B]),
///     T::write_read(0x70, vec![0x02], vec![0x00, 123]),
/// ]);
/// let mut ring = SonarRing::<_, 2>::new(bus.clone(), SonarConfig { groups: 2, ..SonarConfig::default() })?;
/// ring.start_ranging(0)?;
/// ring.start_ranging(1)?;
/// assert_eq!(ring.poll(0)?, Some(Reading::Range(1.23)));
/// assert_eq!(ring.poll(1)?, Some(Reading::Invalid)); // a fault is a reading, not a panic
/// assert!(ring.poll(2).is_err()); // no transducer 2
/// bus.done();
/// # Ok::<(), firmware::drivers::sonar::Error<ErrorKind>>(())
/// ```
#[derive(Debug)]
pub struct SonarRing<I2C, const N: usize> {
    /// The bus, owned.
    i2c: I2C,
    /// Validated configuration.
    config: SonarConfig,
    /// Range register value derived from `config.max_range_m`.
    range_register: u8,
    /// Per-transducer state, index = transducer.
    transducers: [Transducer; N],
    /// Bus faults seen since `new`, saturating.
    faults: u32,
}

impl<I2C: I2c, const N: usize> SonarRing<I2C, N> {
    /// Takes the bus, checks `config` and writes gain and range to every transducer.
    ///
    /// A transducer that faults here is logged, counted and configured again before its
    /// first ranging; the ring starts with every transducer idle.
    ///
    /// # Errors
    ///
    /// [`Error::Config`] if `config` is invalid for `N` transducers (no bus traffic);
    /// [`Error::I2c`] with the last bus error if not one transducer answered. In both cases
    /// the bus is dropped with the driver: pass `&mut bus` to keep it.
    pub fn new(i2c: I2C, config: SonarConfig) -> Result<Self, Error<I2C::Error>> {
        const {
            assert!(
                N >= 1 && N <= MAX_SONARS,
                "fix: a SonarRing has 1..=MAX_SONARS (16) transducers, one per SRF08 address"
            );
        }
        config.validate(N)?;
        let mut ring = Self {
            i2c,
            config,
            range_register: config.range_register(),
            transducers: [Transducer { configured: false, phase: Phase::Idle }; N],
            faults: 0,
        };
        let mut last_error = None;
        for index in 0..N {
            if let Err(e) = ring.configure(index) {
                last_error = Some(e);
            }
        }
        match last_error {
            Some(e) if ring.transducers.iter().all(|t| !t.configured) => Err(Error::I2c(e)),
            _ => Ok(ring),
        }
    }

    /// Gives the bus back.
    pub fn release(self) -> I2C {
        self.i2c
    }

    /// The configuration in use.
    #[must_use]
    pub fn config(&self) -> &SonarConfig {
        &self.config
    }

    /// The range register value written at init: max range = (value + 1) × 43 mm.
    #[must_use]
    pub fn range_register(&self) -> u8 {
        self.range_register
    }

    /// Bus faults seen since [`SonarRing::new`] (saturating at `u32::MAX`).
    #[must_use]
    pub fn fault_count(&self) -> u32 {
        self.faults
    }

    /// Number of firing groups G.
    #[must_use]
    pub fn groups(&self) -> usize {
        self.config.groups
    }

    /// Transducer indices of group `group`, ascending (`group`, `group + G`, …); empty if
    /// `group ≥ G`.
    pub fn group_members(&self, group: usize) -> StepBy<Range<usize>> {
        group_indices(N, self.config.groups, group)
    }

    /// Fires transducer `index` (write `[0x00, 0x51]`); collect it with [`SonarRing::poll`].
    ///
    /// A transducer that faulted before is first configured again (gain, range). A bus fault
    /// is not an error: the fault is logged and counted and the next poll reads `Invalid`.
    /// Firing a transducer that is still ranging re-sends the command; a real SRF08 (and the
    /// simulator) ignores it while ranging, so the next result may be the first ranging's.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidInput`] if `index ≥ N`.
    pub fn start_ranging(&mut self, index: usize) -> Result<(), Error<I2C::Error>> {
        let configured = self.transducers.get(index).ok_or(Error::InvalidInput)?.configured;
        let started = (configured || self.configure(index).is_ok())
            && match self.write(index, &[register::COMMAND, register::RANGE_CM]) {
                Ok(()) => true,
                Err(e) => {
                    self.fault(index, "starting ranging", &e);
                    false
                }
            };
        self.set_phase(index, if started { Phase::Ranging } else { Phase::Faulted });
        Ok(())
    }

    /// Collects transducer `index`'s result: `None` while it is still ranging (reads 0xFF).
    ///
    /// Reads the revision register, then, when ranging has finished, the first echo
    /// (registers 2–3, cm). A result ends the measurement: poll again only after the next
    /// [`SonarRing::start_ranging`]. A bus fault, or a range above the SRF08's 11 m, gives
    /// `Some(Reading::Invalid)` (logged and counted).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidInput`] if `index ≥ N` or the transducer has not been started since
    /// its last result.
    pub fn poll(&mut self, index: usize) -> Result<Option<Reading>, Error<I2C::Error>> {
        let phase = self.transducers.get(index).ok_or(Error::InvalidInput)?.phase;
        match phase {
            Phase::Idle => Err(Error::InvalidInput),
            Phase::Faulted => {
                self.set_phase(index, Phase::Idle);
                Ok(Some(Reading::Invalid))
            }
            Phase::Ranging => {
                let reading = self.read_result(index);
                if reading.is_some() {
                    self.set_phase(index, Phase::Idle);
                }
                Ok(reading)
            }
        }
    }

    /// Fires every transducer of firing group `group` (see [`SonarRing::start_ranging`]).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidInput`] if `group ≥ G`; no transducer is fired then.
    pub fn start_group(&mut self, group: usize) -> Result<(), Error<I2C::Error>> {
        if group >= self.config.groups {
            return Err(Error::InvalidInput);
        }
        for index in self.group_members(group) {
            self.start_ranging(index)?;
        }
        Ok(())
    }

    /// Polls once every member of group `group` that has a measurement pending.
    ///
    /// Members started and not yet collected are polled; each appears in the result with
    /// its reading, or `None` if still ranging (it stays pending). Members with nothing
    /// pending (already collected) are left out, so calling again after an incomplete
    /// collect returns just the members that were `None`. Call it at least
    /// [`MAX_RANGING_TIME_US`] after [`SonarRing::start_group`] to get a complete group from
    /// healthy transducers.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidInput`] if `group ≥ G` or no member has a measurement pending;
    /// nothing is read then.
    pub fn collect_group(&mut self, group: usize) -> Result<GroupReadings, Error<I2C::Error>> {
        if group >= self.config.groups || !self.group_members(group).any(|i| self.is_pending(i)) {
            return Err(Error::InvalidInput);
        }
        let mut readings = GroupReadings::default();
        let mut slots = readings.members.iter_mut();
        for index in self.group_members(group) {
            if !self.is_pending(index) {
                continue;
            }
            let Some(slot) = slots.next() else { break };
            *slot = (index, self.poll(index)?);
            readings.len += 1;
        }
        Ok(readings)
    }

    /// Reads a ranging transducer's result; `None` if not finished, `Invalid` on any fault.
    fn read_result(&mut self, index: usize) -> Option<Reading> {
        let mut revision = [0u8; 1];
        if let Err(e) = self.write_read(index, &[register::COMMAND], &mut revision) {
            self.fault(index, "reading the revision", &e);
            return Some(Reading::Invalid);
        }
        if revision == [register::BUSY] {
            return None;
        }
        let mut echo = [0u8; 2];
        if let Err(e) = self.write_read(index, &[register::FIRST_ECHO_HIGH], &mut echo) {
            self.fault(index, "reading the echo", &e);
            return Some(Reading::Invalid);
        }
        Some(match u16::from_be_bytes(echo) {
            0 => Reading::NoEcho,
            cm if cm <= register::MAX_ECHO_CM => Reading::Range(f32::from(cm) / 100.0),
            cm => {
                log::warn!("sonar {index}: impossible range {cm} cm; reading Invalid");
                self.faults = self.faults.saturating_add(1);
                Reading::Invalid
            }
        })
    }

    /// Writes gain then range to transducer `index`; on a fault, logs and leaves it unconfigured.
    fn configure(&mut self, index: usize) -> Result<(), I2C::Error> {
        let result = self
            .write(index, &[register::MAX_GAIN, self.config.max_gain])
            .and_then(|()| self.write(index, &[register::RANGE, self.range_register]));
        match &result {
            Ok(()) => {}
            Err(e) => self.fault(index, "configuring", e),
        }
        if let Some(t) = self.transducers.get_mut(index) {
            t.configured = result.is_ok();
        }
        result
    }

    /// Logs and counts a bus fault on `index`; it will be configured again before ranging.
    fn fault(&mut self, index: usize, doing: &str, error: &I2C::Error) {
        log::warn!("sonar {index}: bus fault while {doing}: {}; reading Invalid", error.kind());
        self.faults = self.faults.saturating_add(1);
        if let Some(t) = self.transducers.get_mut(index) {
            t.configured = false;
        }
    }

    /// Whether transducer `index` was started and its result is not collected yet.
    fn is_pending(&self, index: usize) -> bool {
        self.transducers.get(index).is_some_and(|t| t.phase != Phase::Idle)
    }

    /// Sets the phase of transducer `index` (no-op for an index out of range).
    fn set_phase(&mut self, index: usize, phase: Phase) {
        if let Some(t) = self.transducers.get_mut(index) {
            t.phase = phase;
        }
    }

    /// `write` to transducer `index`'s address.
    fn write(&mut self, index: usize, bytes: &[u8]) -> Result<(), I2C::Error> {
        self.i2c.write(address(index), bytes)
    }

    /// `write_read` on transducer `index`'s address.
    fn write_read(&mut self, index: usize, bytes: &[u8], buf: &mut [u8]) -> Result<(), I2C::Error> {
        self.i2c.write_read(address(index), bytes, buf)
    }
}

/// 7-bit address of transducer `index` (< MAX_SONARS by the callers' checks).
fn address(index: usize) -> u8 {
    // index < 16, so the cast is exact and the sum ≤ 0x7F.
    register::BASE_ADDRESS.saturating_add((index % MAX_SONARS) as u8)
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
    use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
    use proptest::prelude::*;
    use std::string::ToString;
    use std::vec;
    use std::vec::Vec;

    const NACK_ADDR: ErrorKind = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
    const NACK_DATA: ErrorKind = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data);

    /// Init writes for one transducer with the default config: gain 31, range register 69.
    fn init(addr: u8) -> [T; 2] {
        [T::write(addr, vec![0x01, 0x1F]), T::write(addr, vec![0x02, 0x45])]
    }

    /// Init writes for transducers `0..n` at the defaults.
    fn init_all(n: u8) -> Vec<T> {
        (0..n).flat_map(|i| init(0x70 + i)).collect()
    }

    fn cfg(groups: usize) -> SonarConfig {
        SonarConfig { groups, ..SonarConfig::default() }
    }

    /// A ring of `N` over `expectations` (after the default init), and the mock to `done()`.
    fn ring<const N: usize>(groups: usize, after_init: &[T]) -> (SonarRing<Mock, N>, Mock) {
        let mut all = init_all(N as u8);
        all.extend_from_slice(after_init);
        let mock = Mock::new(&all);
        let ring = SonarRing::<_, N>::new(mock.clone(), cfg(groups)).unwrap();
        (ring, mock)
    }

    #[test]
    fn new_writes_gain_then_range_register_to_every_transducer() {
        let mut mock = Mock::new(&[
            T::write(0x70, vec![0x01, 0x1F]),
            T::write(0x70, vec![0x02, 0x45]),
            T::write(0x71, vec![0x01, 0x1F]),
            T::write(0x71, vec![0x02, 0x45]),
            T::write(0x72, vec![0x01, 0x1F]),
            T::write(0x72, vec![0x02, 0x45]),
            T::write(0x73, vec![0x01, 0x1F]),
            T::write(0x73, vec![0x02, 0x45]),
        ]);
        let ring = SonarRing::<_, 4>::new(mock.clone(), SonarConfig::default()).unwrap();
        assert_eq!(ring.range_register(), 69);
        assert_eq!(ring.fault_count(), 0);
        ring.release();
        mock.done();
    }

    #[test]
    fn range_register_is_the_smallest_43_mm_step_covering_the_range() {
        let reg =
            |m: f32| SonarConfig { max_range_m: m, ..SonarConfig::default() }.range_register();
        assert_eq!(reg(3.0), 69); // 70 × 43 mm = 3.010 m
        assert_eq!(reg(4.3), 99); // exactly 100 × 43 mm
        assert_eq!(reg(0.043), 0);
        assert_eq!(reg(0.001), 0);
        assert_eq!(reg(6.0), 139); // 140 × 43 = 6.020 m
        assert_eq!(reg(11.008), 255);
    }

    #[test]
    fn new_writes_configured_gain_and_range() {
        let mut mock =
            Mock::new(&[T::write(0x70, vec![0x01, 0x08]), T::write(0x70, vec![0x02, 0x8B])]);
        let config = SonarConfig { max_range_m: 6.0, max_gain: 8, groups: 1 };
        SonarRing::<_, 1>::new(mock.clone(), config).unwrap();
        mock.done();
    }

    #[test]
    fn new_rejects_bad_config_without_bus_traffic() {
        let bad = [
            SonarConfig { max_range_m: f32::NAN, ..SonarConfig::default() },
            SonarConfig { max_range_m: 0.0, ..SonarConfig::default() },
            SonarConfig { max_range_m: 11.1, ..SonarConfig::default() },
            SonarConfig { max_range_m: f32::INFINITY, ..SonarConfig::default() },
            SonarConfig { max_gain: 32, ..SonarConfig::default() },
            cfg(0),
            cfg(1),
            cfg(3),
            cfg(5),
            cfg(17),
        ];
        for config in bad {
            let mut mock = Mock::new(&[]);
            let result = SonarRing::<_, 16>::new(mock.clone(), config);
            let want = config.validate(16).unwrap_err();
            assert_eq!(result.unwrap_err(), Error::Config(want), "{config:?}");
            mock.done();
        }
    }

    #[test]
    fn validate_names_the_bad_field() {
        let c = SonarConfig::default();
        assert_eq!(c.validate(0), Err(SonarConfigError::Count));
        assert_eq!(c.validate(17), Err(SonarConfigError::Count));
        let range = SonarConfig { max_range_m: -1.0, ..c };
        assert_eq!(range.validate(16), Err(SonarConfigError::MaxRange));
        let gain = SonarConfig { max_gain: 200, ..c };
        assert_eq!(gain.validate(16), Err(SonarConfigError::MaxGain));
        assert_eq!(cfg(4).validate(5), Err(SonarConfigError::Groups)); // {0, 4}: 4 and 0 touch
        assert_eq!(cfg(4).validate(3), Err(SonarConfigError::Groups)); // more groups than sonars
        assert_eq!(cfg(4).validate(16), Ok(()));
        assert_eq!(cfg(2).validate(16), Ok(()));
        assert_eq!(cfg(1).validate(1), Ok(()));
        assert_eq!(cfg(3).validate(3), Ok(()));
    }

    #[test]
    fn new_fails_with_the_bus_error_when_no_transducer_answers() {
        let mut mock = Mock::new(&[
            T::write(0x70, vec![0x01, 0x1F]).with_error(NACK_ADDR),
            T::write(0x71, vec![0x01, 0x1F]).with_error(NACK_ADDR),
        ]);
        let err = SonarRing::<_, 2>::new(mock.clone(), cfg(2)).unwrap_err();
        assert_eq!(err, Error::I2c(NACK_ADDR));
        mock.done();
    }

    #[test]
    fn fault_on_range_register_write_at_init_is_retried_before_ranging() {
        let mut mock = Mock::new(&[
            T::write(0x70, vec![0x01, 0x1F]),
            T::write(0x70, vec![0x02, 0x45]).with_error(ErrorKind::Bus),
            T::write(0x71, vec![0x01, 0x1F]),
            T::write(0x71, vec![0x02, 0x45]),
            // start 0: configured again first
            T::write(0x70, vec![0x01, 0x1F]),
            T::write(0x70, vec![0x02, 0x45]),
            T::write(0x70, vec![0x00, 0x51]),
            T::write_read(0x70, vec![0x00], vec![0x0B]),
            T::write_read(0x70, vec![0x02], vec![0x00, 0x64]),
        ]);
        let mut ring = SonarRing::<_, 2>::new(mock.clone(), cfg(2)).unwrap();
        assert_eq!(ring.fault_count(), 1);
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Range(1.0))));
        mock.done();
    }

    #[test]
    fn start_ranging_writes_command_0x51_to_register_0() {
        let (mut ring, mut mock) = ring::<2>(2, &[T::write(0x71, vec![0x00, 0x51])]);
        ring.start_ranging(1).unwrap();
        mock.done();
    }

    #[test]
    fn poll_reports_not_ready_while_the_revision_reads_0xff() {
        let (mut ring, mut mock) = ring::<2>(
            2,
            &[
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0xFF]),
                T::write_read(0x70, vec![0x00], vec![0xFF]),
                T::write_read(0x70, vec![0x00], vec![0x0B]),
                T::write_read(0x70, vec![0x02], vec![0x01, 0x2C]),
            ],
        );
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(None));
        assert_eq!(ring.poll(0), Ok(None));
        assert_eq!(ring.poll(0), Ok(Some(Reading::Range(3.0))));
        assert_eq!(ring.fault_count(), 0);
        mock.done();
    }

    #[test]
    fn poll_converts_big_endian_centimetres_to_metres() {
        let (mut ring, mut mock) = ring::<2>(
            2,
            &[
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0x0B]),
                T::write_read(0x70, vec![0x02], vec![0x00, 0x2A]),
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0x0B]),
                T::write_read(0x70, vec![0x02], vec![0x04, 0x4D]),
            ],
        );
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Range(0.42))));
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Range(11.01)))); // 1101 cm, the SRF08's limit
        mock.done();
    }

    #[test]
    fn poll_reports_no_echo_for_a_zero_range() {
        let (mut ring, mut mock) = ring::<2>(
            2,
            &[
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0x0B]),
                T::write_read(0x70, vec![0x02], vec![0x00, 0x00]),
            ],
        );
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::NoEcho)));
        mock.done();
    }

    #[test]
    fn impossible_range_reads_invalid_not_an_obstacle() {
        let (mut ring, mut mock) = ring::<2>(
            2,
            &[
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0x0B]),
                T::write_read(0x70, vec![0x02], vec![0xFF, 0xFF]),
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0x0B]),
                T::write_read(0x70, vec![0x02], vec![0x04, 0x4E]),
            ],
        );
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Invalid)));
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Invalid))); // 1102 cm > 11.008 m
        assert_eq!(ring.fault_count(), 2);
        mock.done();
    }

    #[test]
    fn nack_on_an_absent_address_reads_invalid_without_further_traffic() {
        let (mut ring, mut mock) =
            ring::<2>(2, &[T::write(0x71, vec![0x00, 0x51]).with_error(NACK_ADDR)]);
        ring.start_ranging(1).unwrap();
        assert_eq!(ring.poll(1), Ok(Some(Reading::Invalid)));
        assert_eq!(ring.fault_count(), 1);
        // The result was collected: nothing is pending any more.
        assert_eq!(ring.poll(1), Err(Error::InvalidInput));
        mock.done();
    }

    #[test]
    fn faulted_transducer_is_configured_again_before_its_next_ranging() {
        let (mut ring, mut mock) = ring::<2>(
            2,
            &[
                T::write(0x71, vec![0x00, 0x51]).with_error(NACK_ADDR),
                // next start: gain, range, then the command
                T::write(0x71, vec![0x01, 0x1F]),
                T::write(0x71, vec![0x02, 0x45]),
                T::write(0x71, vec![0x00, 0x51]),
                T::write_read(0x71, vec![0x00], vec![0x0B]),
                T::write_read(0x71, vec![0x02], vec![0x00, 0x32]),
            ],
        );
        ring.start_ranging(1).unwrap();
        assert_eq!(ring.poll(1), Ok(Some(Reading::Invalid)));
        ring.start_ranging(1).unwrap();
        assert_eq!(ring.poll(1), Ok(Some(Reading::Range(0.5))));
        mock.done();
    }

    #[test]
    fn failed_reconfiguration_reads_invalid_and_does_not_fire() {
        let (mut ring, mut mock) = ring::<2>(
            2,
            &[
                T::write(0x70, vec![0x00, 0x51]).with_error(ErrorKind::Other),
                T::write(0x70, vec![0x01, 0x1F]).with_error(NACK_ADDR),
            ],
        );
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Invalid)));
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Invalid)));
        assert_eq!(ring.fault_count(), 2);
        mock.done();
    }

    #[test]
    fn nack_on_data_reading_the_revision_reads_invalid() {
        let (mut ring, mut mock) = ring::<2>(
            2,
            &[
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0x0B]).with_error(NACK_DATA),
            ],
        );
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Invalid)));
        assert_eq!(ring.fault_count(), 1);
        mock.done();
    }

    #[test]
    fn bus_error_reading_the_echo_reads_invalid() {
        let (mut ring, mut mock) = ring::<2>(
            2,
            &[
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0x0B]),
                T::write_read(0x70, vec![0x02], vec![0x00, 0x64])
                    .with_error(ErrorKind::ArbitrationLoss),
            ],
        );
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Invalid)));
        assert_eq!(ring.fault_count(), 1);
        mock.done();
    }

    #[test]
    fn out_of_range_index_or_unstarted_poll_is_invalid_input_without_traffic() {
        let (mut ring, mut mock) = ring::<2>(2, &[]);
        assert_eq!(ring.start_ranging(2), Err(Error::InvalidInput));
        assert_eq!(ring.poll(2), Err(Error::InvalidInput));
        assert_eq!(ring.poll(0), Err(Error::InvalidInput)); // never started
        assert_eq!(ring.start_group(2), Err(Error::InvalidInput));
        assert_eq!(ring.collect_group(2), Err(Error::InvalidInput));
        assert_eq!(ring.collect_group(0), Err(Error::InvalidInput));
        mock.done();
    }

    #[test]
    fn firing_again_while_ranging_discards_the_pending_result() {
        let (mut ring, mut mock) = ring::<2>(
            2,
            &[
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0xFF]),
                T::write(0x70, vec![0x00, 0x51]),
                T::write_read(0x70, vec![0x00], vec![0x0B]),
                T::write_read(0x70, vec![0x02], vec![0x00, 0xC8]),
            ],
        );
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(None));
        ring.start_ranging(0).unwrap();
        assert_eq!(ring.poll(0), Ok(Some(Reading::Range(2.0))));
        mock.done();
    }

    #[test]
    fn group_cycle_fires_non_adjacent_transducers_and_collects_every_reading() {
        let mut after_init = Vec::new();
        let mut expected = Vec::new();
        for g in 0..4u8 {
            let members = [g, g + 4, g + 8, g + 12];
            for &i in &members {
                after_init.push(T::write(0x70 + i, vec![0x00, 0x51]));
            }
            for &i in &members {
                after_init.push(T::write_read(0x70 + i, vec![0x00], vec![0x0B]));
                // transducer i sees an echo at (i + 1) × 10 cm
                after_init.push(T::write_read(0x70 + i, vec![0x02], vec![0x00, (i + 1) * 10]));
                expected.push((usize::from(i), Some(Reading::Range(f32::from(i + 1) / 10.0))));
            }
        }
        let (mut ring, mut mock) = ring::<16>(4, &after_init);
        assert_eq!(ring.groups(), 4);
        let mut got = Vec::new();
        for g in 0..ring.groups() {
            assert_eq!(ring.group_members(g).collect::<Vec<_>>(), vec![g, g + 4, g + 8, g + 12]);
            ring.start_group(g).unwrap();
            let readings = ring.collect_group(g).unwrap();
            assert!(readings.is_complete());
            got.extend(readings.iter());
        }
        assert_eq!(got, expected);
        assert_eq!(ring.group_members(4).count(), 0);
        mock.done();
    }

    #[test]
    fn collect_group_again_returns_only_the_members_still_pending() {
        let (mut ring, mut mock) = ring::<4>(
            2,
            &[
                T::write(0x70, vec![0x00, 0x51]),
                T::write(0x72, vec![0x00, 0x51]).with_error(NACK_ADDR),
                // first collect: 0 is still ranging; 2 faulted at start (no traffic)
                T::write_read(0x70, vec![0x00], vec![0xFF]),
                // second collect: only 0 is read
                T::write_read(0x70, vec![0x00], vec![0x0B]),
                T::write_read(0x70, vec![0x02], vec![0x00, 0x00]),
            ],
        );
        ring.start_group(0).unwrap();
        let first = ring.collect_group(0).unwrap();
        assert!(!first.is_complete());
        assert_eq!(first.iter().collect::<Vec<_>>(), vec![(0, None), (2, Some(Reading::Invalid))]);
        assert_eq!(first.get(1), None); // not a member
        let second = ring.collect_group(0).unwrap();
        assert!(second.is_complete());
        assert_eq!(second.iter().collect::<Vec<_>>(), vec![(0, Some(Reading::NoEcho))]);
        // Everything collected: a third collect has nothing to read.
        assert_eq!(ring.collect_group(0), Err(Error::InvalidInput));
        mock.done();
    }

    #[test]
    fn release_returns_the_bus_and_a_borrowed_bus_stays_with_the_caller() {
        let mut mock = Mock::new(&init_all(1));
        let mut bus = mock.clone();
        let ring = SonarRing::<_, 1>::new(&mut bus, cfg(1)).unwrap();
        let _bus_ref: &mut Mock = ring.release();
        mock.done();
    }

    #[test]
    fn error_displays_and_exposes_the_bus_error_as_source() {
        use core::error::Error as _;
        #[derive(Debug)]
        struct BusDown;
        impl fmt::Display for BusDown {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("bus down")
            }
        }
        impl core::error::Error for BusDown {}
        let e = Error::I2c(BusDown);
        assert_eq!(e.to_string(), "I2C bus error: no sonar transducer answered");
        assert_eq!(e.source().map(|s| s.to_string()), Some("bus down".into()));
        assert!(Error::<BusDown>::InvalidInput.source().is_none());
        let bad = Error::<BusDown>::Config(SonarConfigError::Groups);
        assert!(bad.source().is_some_and(|s| s.to_string().starts_with("sonar groups")));
        // The `Copy` summary keeps the bus error's kind.
        let kind = SonarErrorKind::from(Error::I2c(embedded_hal::i2c::ErrorKind::Overrun));
        assert_eq!(kind, SonarErrorKind::I2c(embedded_hal::i2c::ErrorKind::Overrun));
        assert!(kind.to_string().starts_with("I2C bus error"));
    }

    proptest! {
        #[test]
        fn validation_accepts_exactly_the_schedules_that_keep_neighbours_apart(
            count in 1usize..=16,
            groups in 0usize..=17,
        ) {
            // Brute force over the ring: do two neighbours share a group?
            let together = (0..count).any(|i| {
                let next = (i + 1) % count;
                next != i && i % groups.max(1) == next % groups.max(1)
            });
            let valid = cfg(groups).validate(count).is_ok();
            prop_assert_eq!(valid, groups >= 1 && groups <= count && !together);
        }

        #[test]
        fn groups_partition_the_ring(count in 1usize..=16, groups in 1usize..=16) {
            let mut seen = vec![0u8; count];
            for g in 0..groups {
                for i in group_indices(count, groups, g) {
                    prop_assert_eq!(i % groups, g);
                    seen[i] += 1;
                }
            }
            prop_assert!(seen.iter().all(|&n| n == 1));
            prop_assert_eq!(group_indices(count, groups, groups).count(), 0);
        }
    }
}
