//! Range noise and dropouts match their settings over many seeded samples, and are
//! deterministic for a seed.

use embedded_hal::i2c::{ErrorKind, I2c, NoAcknowledgeSource};
use firmware::geometry::Pose;
use hal_sim::devices::SimI2c;
use hal_sim::rng::Rng;
use hal_sim::sonar::{Measurement, SonarModel};
use hal_sim::testkit;
use hal_sim::world::World;

/// A wall 1.5 m from transducer 0's face (robot at (6, 6) facing +x; wall face x = 7.7).
fn wall_world() -> World<'static> {
    testkit::wall_world(7.7)
}

/// `n` rangings of transducer 0 through the bus: Some(cm) or None for a dropout.
fn rangings(sonar: SonarModel, seed: u64, n: usize) -> Vec<Option<u16>> {
    let world = wall_world();
    let cell = testkit::core(&world, sonar, Pose::new(6.0, 6.0, 0.0), seed);
    let mut bus = SimI2c::new(&cell);
    (0..n)
        .map(|_| {
            bus.write(0x70, &[0x00, 0x51]).unwrap();
            cell.borrow_mut().advance(65_000);
            let mut b = [0u8; 2];
            match bus.write_read(0x70, &[0x02], &mut b) {
                Ok(()) => Some(u16::from_be_bytes(b)),
                Err(e) => {
                    assert_eq!(e, ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data));
                    None
                }
            }
        })
        .collect()
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[test]
fn range_noise_has_the_set_standard_deviation() {
    for (noise_m, seed) in [(0.05f32, 1u64), (0.02, 2), (0.1, 3)] {
        let sonar = SonarModel { noise_m, ..SonarModel::default() };
        let cm: Vec<f64> =
            rangings(sonar, seed, 4000).into_iter().map(|c| f64::from(c.unwrap())).collect();
        let (mean, std) = mean_std(&cm);
        // 4000 samples: the mean's standard error is σ/63, the std's about σ/90.
        let sigma = f64::from(noise_m) * 100.0;
        // Quantising to whole cm adds 1/12 cm² of variance.
        let want_std = (sigma * sigma + 1.0 / 12.0).sqrt();
        eprintln!("noise {noise_m} m: mean {mean:.3} cm, std {std:.3} cm (want {want_std:.3})");
        assert!((mean - 150.0).abs() < 4.0 * sigma / 63.0 + 0.05, "σ {noise_m}: mean {mean}");
        assert!((std - want_std).abs() < 0.06 * want_std, "σ {noise_m}: std {std} vs {want_std}");
    }
}

#[test]
fn no_noise_gives_the_exact_distance_every_time() {
    let cm = rangings(SonarModel::default(), 9, 50);
    assert!(cm.iter().all(|&c| c == Some(150)), "{cm:?}");
}

#[test]
fn dropouts_happen_at_the_set_rate() {
    for (dropout, seed) in [(0.1f32, 4u64), (0.3, 5), (0.0, 6)] {
        let sonar = SonarModel { dropout, ..SonarModel::default() };
        let n = 5000;
        let lost = rangings(sonar, seed, n).iter().filter(|c| c.is_none()).count();
        let rate = lost as f64 / n as f64;
        let p = f64::from(dropout);
        eprintln!("dropout {dropout}: measured rate {rate:.4} over {n}");
        let tol = 4.0 * (p * (1.0 - p) / n as f64).sqrt() + 1e-9;
        assert!((rate - p).abs() <= tol, "dropout {dropout}: rate {rate}");
    }
}

#[test]
fn noise_and_faults_are_deterministic_for_a_seed() {
    let sonar = SonarModel { noise_m: 0.03, dropout: 0.2, ..SonarModel::default() };
    let a = rangings(sonar, 42, 300);
    let b = rangings(sonar, 42, 300);
    let c = rangings(sonar, 43, 300);
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn the_model_draws_gaussian_noise_without_the_bus() {
    let world = wall_world();
    let sonar = SonarModel { noise_m: 0.05, ..SonarModel::default() };
    let mut rng = Rng::new(11);
    let robot = Pose::new(6.0, 6.0, 0.0);
    let d: Vec<f64> = (0..20_000)
        .map(|_| match sonar.measure(&world, robot, 0, 3.0, &mut rng) {
            Measurement::Echo(d) => f64::from(d),
            other => panic!("{other:?}"),
        })
        .collect();
    let (mean, std) = mean_std(&d);
    assert!((mean - 1.5).abs() < 0.002, "{mean}");
    assert!((std - 0.05).abs() < 0.002, "{std}");
    // About 68 % within one σ.
    let within = d.iter().filter(|x| (*x - 1.5).abs() < 0.05).count() as f64 / d.len() as f64;
    assert!((within - 0.6827).abs() < 0.015, "{within}");
}
