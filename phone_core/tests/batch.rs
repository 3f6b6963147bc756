//! The batch codec, the batcher's alignment and the sealing of batches.

use prost::Message;
use rendezvous_phone_core::batch::{decode_batch, encode_batch, Batcher, ACCELERATION_SCALE_MPS2};
use rendezvous_phone_core::contract::PADDED_BATCH_BYTES;
use rendezvous_phone_core::fields::Fields;
use rendezvous_phone_core::imu::grid::{UniformImuSeries, SAMPLE_PERIOD_NS};
use rendezvous_phone_core::proto::ImuBatch;
use rendezvous_phone_core::sealing::{open_sealed_batch, pad_batch, BatchSealer};

const NOT_BEFORE: i64 = 1_796_000_000_003_000_000;

fn series(start_utc_ns: i64, count: usize) -> UniformImuSeries {
    UniformImuSeries {
        start_utc_ns,
        period_ns: SAMPLE_PERIOD_NS,
        acceleration_mps2: (0..count).map(|i| [(i as f64 * 0.1).sin(), 0.3, -70.0]).collect(),
        rotation_rate_radps: (0..count).map(|i| [0.01 * i as f64, 0.0, -0.5]).collect(),
        gap: (0..count).map(|i| i == 3).collect(),
        clock_uncertainty_ns: 1234,
    }
}

#[test]
fn a_batch_decodes_to_its_values_within_half_a_count_with_gaps_and_saturation() {
    let input = series(NOT_BEFORE, 20);
    let (batch, saturated) = encode_batch(&input, 5, Fields::ALL);
    assert_eq!(saturated, 20, "-70 m/s² is beyond int16 counts of 2 mm/s²");
    assert_eq!(&batch.acceleration_delta_counts[9..12], &[0, 0, 0], "a gap repeats the previous counts");
    let decoded = decode_batch(&ImuBatch::decode(batch.encode_to_vec().as_slice()).unwrap()).unwrap();
    assert_eq!((decoded.sequence, decoded.gap, decoded.clock_uncertainty_ns), (5, input.gap.clone(), 1234));
    let acceleration = decoded.acceleration_mps2.unwrap();
    let half = f64::from(ACCELERATION_SCALE_MPS2) / 2.0 + 1e-12;
    for i in (0..20).filter(|&i| i != 3) {
        assert!((acceleration[i][0] - input.acceleration_mps2[i][0]).abs() <= half);
        assert_eq!(acceleration[i][2], -32768.0 * f64::from(ACCELERATION_SCALE_MPS2));
    }
    let (only, _) = encode_batch(&input, 5, Fields { acceleration: true, rotation_rate: false });
    assert!(only.rotation_rate_delta_counts.is_empty() && only.rotation_rate_scale == 0.0);
    assert!(decode_batch(&ImuBatch { sample_count: 0, ..batch.clone() }).is_err());
    assert!(decode_batch(&ImuBatch { fields: vec![1, 1], ..batch }).is_err());
}

#[test]
fn batches_are_cut_on_sequence_multiples_and_never_outside_the_grant() {
    let not_after = NOT_BEFORE + 10_000_000_000;
    let mut batcher = Batcher::new(NOT_BEFORE, Fields::ALL, 20, Some(not_after));
    // Starts 5 samples before the grant's first grid point, at grid index 7 past a multiple of 20.
    let first = (NOT_BEFORE / SAMPLE_PERIOD_NS + 1) * SAMPLE_PERIOD_NS;
    let batches = batcher.push(&series(first - 5 * SAMPLE_PERIOD_NS, 50));
    assert_eq!(batcher.early_samples, 5);
    assert_eq!(batches.iter().map(|b| (b.sequence, b.sample_count)).collect::<Vec<_>>(), vec![(1, 19), (20, 20)]);
    assert_eq!(batcher.next_completion_utc_ns(), Some((NOT_BEFORE / SAMPLE_PERIOD_NS + 59) * SAMPLE_PERIOD_NS));
    // A jump in the grid sends the partial batch first.
    let after_jump = batcher.push(&series(first + 100 * SAMPLE_PERIOD_NS, 5));
    assert_eq!(after_jump.iter().map(|b| (b.sequence, b.sample_count)).collect::<Vec<_>>(), vec![(40, 6)]);
    assert_eq!(batcher.flush().iter().map(|b| (b.sequence, b.sample_count)).collect::<Vec<_>>(), vec![(101, 5)]);
    let late = batcher.push(&series((not_after / SAMPLE_PERIOD_NS - 2) * SAMPLE_PERIOD_NS, 10));
    // Grid samples 998 and 999 end a batch; 1000 (at the grant's end) waits; the 7 after it are never sent.
    assert_eq!(late.iter().map(|b| (b.sequence, b.sample_count)).collect::<Vec<_>>(), vec![(998, 2)]);
    assert_eq!(batcher.expired_samples, 7);
}

#[test]
fn padding_lands_every_batch_size_on_a_contract_size_except_the_few_holes() {
    let mut unpadded = 0;
    for count in 1..=300 {
        let (batch, _) = encode_batch(&series(NOT_BEFORE, count), 0, Fields::ALL);
        let padded = pad_batch(&batch);
        if !PADDED_BATCH_BYTES.contains(&padded.len()) {
            unpadded += 1;
            assert_eq!(padded.len(), batch.encoded_len(), "an unpadded batch is its own bytes");
        }
        assert_eq!(ImuBatch { padding: Vec::new(), ..ImuBatch::decode(padded.as_slice()).unwrap() }, batch);
    }
    assert!(unpadded <= 3, "{unpadded} batch sizes fell in holes");
}

#[test]
fn a_sealed_batch_opens_only_for_its_key_and_ride() {
    let key = [7u8; 32];
    let sealer = BatchSealer::new(key, "ride-1", [1; 16]);
    let (batch, _) = encode_batch(&series(NOT_BEFORE, 20), 42, Fields::ALL);
    let sealed = sealer.seal(&batch).encode_to_vec();
    let opened = open_sealed_batch(&sealed, &key, "ride-1").unwrap();
    assert_eq!(ImuBatch { padding: Vec::new(), ..opened.clone() }, batch);
    assert!(PADDED_BATCH_BYTES.contains(&opened.encoded_len()));
    assert!(open_sealed_batch(&sealed, &key, "ride-2").is_err());
    assert!(open_sealed_batch(&sealed, &[8u8; 32], "ride-1").is_err());
    assert_ne!(sealer.seal(&batch).nonce, sealer.seal(&batch).nonce, "a fresh nonce per batch");
}
