//! The IMU pipeline's stages on small inputs whose answer is known (parity with Python on real recordings
//! is `tests/phone_core/test_pipeline_parity.py`).

use rendezvous_phone_core::imu::checks::{InputError, SampleChecker, EARLIEST_UTC_NS};
use rendezvous_phone_core::imu::clock::{BootClockEstimator, ClockOptions};
use rendezvous_phone_core::imu::filter::LowPassFilter;
use rendezvous_phone_core::imu::grid::{GridOptions, GridResampler, UniformImuSeries, SAMPLE_PERIOD_NS};
use rendezvous_phone_core::imu::motion::{
    acceleration_magnitude_std, is_sufficient_motion, MotionMonitor, LOW_MOTION_STD_MPS2, STILL_PHONE_STD_MPS2,
};
use rendezvous_phone_core::imu::pipeline::{join_runs, ImuPipeline, PipelineOptions};
use rendezvous_phone_core::imu::recording::parse_recording_csv;
use rendezvous_phone_core::imu::samples::{
    seconds_to_ns, CoreMotionSample, ImuSample, RawSample, STANDARD_GRAVITY_MPS2,
};

const UTC: i64 = 1_796_000_000_000_000_000;

fn raw(since_boot_ns: i64, a: f64) -> RawSample {
    RawSample { since_boot_ns, acceleration_mps2: [a, 0.0, 0.0], rotation_rate_radps: [0.0, 0.0, a / 10.0] }
}

#[test]
fn core_motion_user_acceleration_flips_sign_and_becomes_mps2() {
    let sample = CoreMotionSample {
        seconds_since_boot: 1.5,
        user_acceleration_g: [1.0, -0.5, 0.0],
        rotation_rate_radps: [0.1, 0.2, 0.3],
    };
    let converted = sample.to_raw();
    assert_eq!(converted.since_boot_ns, 1_500_000_000);
    assert_eq!(converted.acceleration_mps2, [-STANDARD_GRAVITY_MPS2, 0.5 * STANDARD_GRAVITY_MPS2, -0.0]);
    assert_eq!(converted.rotation_rate_radps, [0.1, 0.2, 0.3]);
    assert_eq!(seconds_to_ns(2.5e-9), 2, "ties go to even, as numpy's rint");
    assert_eq!(seconds_to_ns(3.5e-9), 4);
}

#[test]
fn the_checker_counts_each_bad_sample_by_reason_and_keeps_the_good_ones() {
    let mut checker = SampleChecker::new();
    let mut samples =
        vec![raw(10, 1.0), raw(20, f64::NAN), raw(30, 1000.0), raw(40, 1.0), raw(40, 1.0), raw(35, 1.0), raw(50, 1.0)];
    samples[3].since_boot_ns = 40;
    let mut received = vec![UTC; samples.len()];
    received[6] = EARLIEST_UTC_NS - 1;
    let accepted = checker.accept(&samples, Some(&received));
    assert_eq!(accepted, vec![0, 3]);
    let counted: Vec<(&str, u64)> = checker.rejections.iter().map(|(k, v)| (*k, *v)).collect();
    assert_eq!(
        counted,
        vec![
            ("bad_receipt_time", 1),
            ("duplicate_time", 1),
            ("impossible_magnitude", 1),
            ("non_finite", 1),
            ("time_backwards", 1)
        ]
    );
}

#[test]
fn metres_per_second_squared_passed_as_g_are_refused() {
    let mut checker = SampleChecker::new();
    let gs = vec![[0.1, 0.05, 0.0]; 20];
    assert_eq!(checker.check_core_motion_units(&gs, None), Ok(()));
    let mps2 = vec![[3.0, 1.0, 9.8]; 20];
    assert!(matches!(checker.check_core_motion_units(&mps2, None), Err(InputError::LikelyUnits(_))));
}

fn stamped(utc_ns: i64, a: f64) -> ImuSample {
    ImuSample { utc_ns, acceleration_mps2: [a, 0.0, 0.0], rotation_rate_radps: [0.0; 3] }
}

#[test]
fn the_grid_interpolates_marks_holes_as_gaps_and_restarts_after_a_jump() {
    let mut grid = GridResampler::new(GridOptions::default());
    let start = 1000 * SAMPLE_PERIOD_NS;
    // Samples 5 ms after each grid point: every point is halfway between two of them.
    let mut samples: Vec<ImuSample> =
        (0..10).map(|i| stamped(start + i * SAMPLE_PERIOD_NS + 5_000_000, i as f64)).collect();
    // A 60 ms hole (over the 35 ms limit), then more samples.
    samples.extend((16..20).map(|i| stamped(start + i * SAMPLE_PERIOD_NS + 5_000_000, i as f64)));
    let runs = grid.push(&samples, 7);
    assert_eq!(runs.len(), 1);
    let run = &runs[0];
    assert_eq!(run.start_utc_ns, start + SAMPLE_PERIOD_NS);
    assert_eq!(run.acceleration_mps2[0][0], 0.5);
    let gaps: Vec<usize> = run.gap.iter().enumerate().filter(|(_, g)| **g).map(|(i, _)| i).collect();
    assert_eq!(gaps, (9..16).collect::<Vec<_>>());
    assert!(gaps.iter().all(|&i| run.acceleration_mps2[i][0] == 8.5), "gap points hold the last measured value");
    assert_eq!(run.clock_uncertainty_ns, 7);
    let later =
        grid.push(&[stamped(start + 400 * SAMPLE_PERIOD_NS, 1.0), stamped(start + 401 * SAMPLE_PERIOD_NS, 2.0)], 0);
    assert_eq!(grid.rejections.get("grid_restart"), Some(&1));
    assert_eq!(later[0].start_utc_ns, start + 400 * SAMPLE_PERIOD_NS);
    assert_eq!(grid.push(&[stamped(start, 0.0)], 0), vec![]);
    assert_eq!(grid.rejections.get("out_of_order"), Some(&1));
}

fn series(values: &[f64], gap: &[bool]) -> UniformImuSeries {
    UniformImuSeries {
        start_utc_ns: 0,
        period_ns: SAMPLE_PERIOD_NS,
        acceleration_mps2: values.iter().map(|&v| [v, -v, 2.0 * v]).collect(),
        rotation_rate_radps: values.iter().map(|&v| [v; 3]).collect(),
        gap: gap.to_vec(),
        clock_uncertainty_ns: 0,
    }
}

#[test]
fn the_low_pass_starts_in_steady_state_holds_through_gaps_and_attenuates_fast_motion() {
    let mut filter = LowPassFilter::default();
    let constant = filter.process(&series(&[1.25; 50], &[false; 50]));
    assert!(constant
        .acceleration_mps2
        .iter()
        .all(|row| (row[0] - 1.25).abs() < 1e-12 && (row[1] + 1.25).abs() < 1e-12));
    let mut gap = vec![false; 6];
    gap[3] = true;
    let held = filter.process(&series(&[1.25, 1.25, 1.25, 99.0, 2.0, 2.0], &gap));
    assert_eq!(held.acceleration_mps2[3], held.acceleration_mps2[2]);
    assert_eq!(held.acceleration_mps2[4][0], 2.0, "after a gap the filter restarts at the new value");
    let mut fresh = LowPassFilter::default();
    let alternating: Vec<f64> = (0..400).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
    let out = fresh.process(&series(&alternating, &vec![false; 400]));
    assert!(out.acceleration_mps2[300..].iter().all(|row| row[0].abs() < 0.02), "50 Hz is far above the 8 Hz cut-off");
}

#[test]
fn the_clock_follows_the_least_delayed_receipts_and_never_runs_backwards() {
    let mut clock = BootClockEstimator::new(ClockOptions::default());
    let boot_utc_ns = UTC;
    let since_boot: Vec<i64> = (0..3000).map(|i| 5_000_000_000 + i * 10_000_000).collect();
    // Delays of 1-4 ms, the smallest (1 ms) in every bucket.
    let received: Vec<i64> =
        since_boot.iter().enumerate().map(|(i, t)| boot_utc_ns + t + 1_000_000 + (i as i64 % 4) * 1_000_000).collect();
    let mut utc = Vec::new();
    for (times, receipts) in since_boot.chunks(37).zip(received.chunks(37)) {
        utc.extend(clock.update(times, receipts));
    }
    assert!(utc.windows(2).all(|pair| pair[1] > pair[0]));
    assert!(utc[2000..].iter().zip(&since_boot[2000..]).all(|(u, t)| u - t - boot_utc_ns == 1_000_000));
    assert_eq!(clock.offset_ns(since_boot[2999]), Some(boot_utc_ns + 1_000_000));
    assert_eq!(clock.uncertainty_ns(), 0);
    // The wall clock is set back by 10 s: the estimator starts over.
    let back: Vec<i64> = (0..100).map(|i| 40_000_000_000 + i * 10_000_000).collect();
    let receipts: Vec<i64> = back.iter().map(|t| boot_utc_ns - 10_000_000_000 + t + 1_000_000).collect();
    clock.update(&back, &receipts);
    assert_eq!(clock.steps_detected, 1);
}

#[test]
fn the_motion_hint_speaks_once_the_window_is_full_and_when_it_changes() {
    let mut monitor = MotionMonitor::default();
    let still = series(&[0.01; 499], &[false; 499]);
    assert_eq!(monitor.push(&still), None);
    let first = monitor.push(&series(&[0.01; 10], &[false; 10])).expect("the window is full");
    assert!(!first.sufficient && first.acceleration_std_mps2 < STILL_PHONE_STD_MPS2);
    let moving: Vec<f64> = (0..500).map(|i| (i as f64 * 0.3).sin()).collect();
    assert!(monitor.push(&series(&moving, &[false; 500])).is_some_and(|status| status.sufficient));
    assert_eq!(monitor.push(&series(&moving[..20], &[false; 20])), None, "no change, nothing said");
    // The window rule itself: |a| std, non-finite rows ignored.
    let window = [[3.0, 4.0, 0.0], [f64::NAN, 0.0, 0.0], [0.0, 0.0, 7.0]];
    assert_eq!(acceleration_magnitude_std(&window), 1.0);
    assert!(is_sufficient_motion(1.0, LOW_MOTION_STD_MPS2) && !is_sufficient_motion(0.01, LOW_MOTION_STD_MPS2));
}

#[test]
fn a_recording_csv_goes_through_the_pipeline_and_joined_runs_fill_the_restart_with_gaps() {
    let mut text = String::from("timestamp,received_utc_ns,user_acceleration_x,user_acceleration_y,user_acceleration_z,rotation_rate_x,rotation_rate_y,rotation_rate_z\n");
    for i in 0..300 {
        let t = 100.0 + i as f64 * 0.0101;
        text.push_str(&format!(
            "{t},{},{},0.0,0.0,0.1,0.0,0.0\n",
            UTC + (t * 1e9) as i64 + 500_000,
            (t * 3.0).sin() * 0.1
        ));
    }
    text.push_str("bad,row\n");
    let recording = parse_recording_csv(&text).unwrap();
    assert_eq!((recording.samples.len(), recording.malformed_rows), (300, 1));
    let mut pipeline = ImuPipeline::new(PipelineOptions::default()).unwrap();
    let runs = pipeline.push_core_motion(&recording.samples, Some(&recording.received_utc_ns), None).unwrap();
    let joined = join_runs(&runs, SAMPLE_PERIOD_NS);
    assert!(joined.len() >= 300 && !joined.gap.contains(&true));
    assert_eq!(joined.start_utc_ns % SAMPLE_PERIOD_NS, 0);
    let mut second = joined.slice(0, 10);
    second.start_utc_ns = joined.end_utc_ns() + 5 * SAMPLE_PERIOD_NS;
    let both = join_runs(&[joined.clone(), second], SAMPLE_PERIOD_NS);
    assert_eq!(both.len(), joined.len() + 15);
    assert!(both.gap[joined.len()..joined.len() + 5].iter().all(|g| *g));
    assert!(parse_recording_csv("timestamp,foo\n").is_err());
}
