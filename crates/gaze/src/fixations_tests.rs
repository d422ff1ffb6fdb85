//! Synthetic fixation/saccade sequences with known boundaries.

use super::*;

const RATE: f64 = 90.0;

/// A head-frame gaze `yaw` degrees to the left of straight ahead (-z) and `pitch` up.
fn gaze(yaw: f64, pitch: f64) -> DVec3 {
    let (y, p) = (yaw.to_radians(), pitch.to_radians());
    DVec3::new(-y.sin() * p.cos(), p.sin(), -y.cos() * p.cos())
}

/// One subject's samples at 90 Hz with the given (yaw, pitch) and validity; the head turns
/// slowly, which must not matter (detection is on the head-frame gaze).
fn recording(angles: &[(f64, f64, bool)]) -> Recording {
    let samples = angles
        .iter()
        .enumerate()
        .map(|(i, &(yaw, pitch, valid))| GazeSample {
            subject: 0,
            index: i as u32,
            t: i as f64 / RATE,
            valid,
            gaze: SampleGaze::Head {
                head_position: DVec3::new(0.0, 1.6, 2.0 + 0.001 * i as f64),
                head_rotation: DQuat::from_rotation_y((0.05 * i as f64).to_radians()),
                eye_offset: DVec3::ZERO,
                gaze: gaze(yaw, pitch),
            },
            model_yaw_deg: None,
            stimulus: None,
        })
        .collect();
    Recording {
        subjects: vec!["P01".into()],
        samples,
        stimuli: Vec::new(),
    }
}

/// Deterministic jitter of +-`amp` degrees on both axes (point-to-point steps up to 2 amp).
fn jitter(i: usize, amp: f64) -> (f64, f64) {
    let s = |k: usize| if k.is_multiple_of(2) { amp } else { -amp };
    (s(i), s(i / 2))
}

/// Fixation at 0 deg for samples 0..=29, a saccade through 2, 4, 6, 8 deg (samples 30..=33,
/// 180 deg/s), fixation at 10 deg for samples 34..=63, each with +-0.1 deg jitter.
fn two_fixations() -> Vec<(f64, f64, bool)> {
    (0..64)
        .map(|i| {
            let base = match i {
                0..=29 => 0.0,
                30..=33 => 2.0 * (i - 29) as f64,
                _ => 10.0,
            };
            let (dx, dy) = if (30..=33).contains(&i) {
                (0.0, 0.0)
            } else {
                jitter(i, 0.1)
            };
            (base + dx, dy, true)
        })
        .collect()
}

fn runs(f: &Fixations) -> Vec<(usize, usize)> {
    f.fixations.iter().map(|x| (x.first, x.last)).collect()
}

fn detect(rec: &Recording, detector: Detector) -> Fixations {
    detect_fixations(rec, &FixationParams::new(detector))
}

/// Each found boundary is within one sample of the expected one.
fn assert_boundaries(found: &[(usize, usize)], expected: &[(usize, usize)]) {
    assert_eq!(found.len(), expected.len(), "{found:?} vs {expected:?}");
    for (&(a, b), &(x, y)) in found.iter().zip(expected) {
        assert!(
            a.abs_diff(x) <= 1 && b.abs_diff(y) <= 1,
            "{found:?} vs {expected:?}"
        );
    }
}

#[test]
fn both_detectors_find_the_saccade_boundaries() {
    let rec = recording(&two_fixations());
    for detector in [Detector::Ivt, Detector::Idt] {
        let f = detect(&rec, detector);
        assert_boundaries(&runs(&f), &[(0, 29), (34, 63)]);
        assert_eq!(f.counts.fixations, 2, "{detector:?}");
    }
    // Point-to-point velocity: the first saccade sample is fast, and so is the first sample of
    // the second fixation (the last step of the saccade lands on it).
    assert_eq!(runs(&detect(&rec, Detector::Ivt)), vec![(0, 29), (35, 63)]);
    assert_eq!(runs(&detect(&rec, Detector::Idt)), vec![(0, 29), (34, 63)]);
}

#[test]
fn noise_below_threshold_does_not_split_a_fixation() {
    // +-0.11 deg: steps of at most 0.31 deg (28 deg/s at 90 Hz), dispersion 0.44 deg.
    let angles: Vec<_> = (0..90)
        .map(|i| {
            let (dx, dy) = jitter(i, 0.11);
            (5.0 + dx, dy, true)
        })
        .collect();
    let rec = recording(&angles);
    for detector in [Detector::Ivt, Detector::Idt] {
        assert_eq!(runs(&detect(&rec, detector)), vec![(0, 89)], "{detector:?}");
    }
}

#[test]
fn an_invalid_sample_splits_a_fixation_and_is_never_merged_over() {
    let mut angles = two_fixations();
    angles[15].2 = false;
    let rec = recording(&angles);
    for detector in [Detector::Ivt, Detector::Idt] {
        let f = detect(&rec, detector);
        assert_boundaries(&runs(&f), &[(0, 14), (16, 29), (34, 63)]);
    }
    // A NaN direction is unusable too.
    let mut rec = recording(&two_fixations());
    if let SampleGaze::Head { gaze, .. } = &mut rec.samples[15].gaze {
        *gaze = DVec3::NAN;
    }
    assert_boundaries(
        &runs(&detect(&rec, Detector::Ivt)),
        &[(0, 14), (16, 29), (34, 63)],
    );
}

#[test]
fn a_one_sample_glitch_is_merged_and_short_fixations_are_dropped() {
    // A 3 deg spike at sample 20 splits I-VT into (0, 19) and (22, 59); they are 33 ms and 0
    // deg apart, so merged.
    let mut angles: Vec<_> = (0..60).map(|_| (0.0, 0.0, true)).collect();
    angles[20].0 = 3.0;
    let rec = recording(&angles);
    let f = detect(&rec, Detector::Ivt);
    assert_eq!(runs(&f), vec![(0, 59)]);
    assert_eq!(f.counts.merged, 1);
    let unmerged = FixationParams {
        merge_max_gap_s: 0.0,
        ..FixationParams::new(Detector::Ivt)
    };
    assert_eq!(
        runs(&detect_fixations(&rec, &unmerged)),
        vec![(0, 19), (22, 59)]
    );
    // A minimum duration of 0.3 s keeps only the 37-sample run (0.41 s).
    let long = FixationParams {
        min_duration_s: 0.3,
        ..unmerged
    };
    let f = detect_fixations(&rec, &long);
    assert_eq!(runs(&f), vec![(22, 59)]);
    assert_eq!(f.counts.dropped_short, 1);
}

#[test]
fn a_fixation_becomes_one_sample_with_its_mean_pose_centre_time_and_duration() {
    let rec = recording(&two_fixations());
    let f = detect(&rec, Detector::Idt);
    assert_eq!(f.recording.samples.len(), 2);
    assert_eq!(f.recording.subjects, rec.subjects);
    let s = &f.recording.samples[1];
    assert_eq!((s.subject, s.index, s.valid), (0, 1, true));
    assert!((s.t - 0.5 * (34.0 + 63.0) / RATE).abs() < 1e-12);
    assert!((f.durations[1] - 29.0 / RATE).abs() < 1e-12);
    let SampleGaze::Head {
        head_position,
        head_rotation,
        gaze: g,
        ..
    } = s.gaze
    else {
        panic!("head form expected");
    };
    // The jitter averages out to within 0.1 deg of 10 deg.
    assert!(angle_deg(g, gaze(10.0, 0.0)) < 0.1);
    let mid = 0.5 * (34.0 + 63.0);
    assert!((head_position.z - (2.0 + 0.001 * mid)).abs() < 1e-9);
    let expect = DQuat::from_rotation_y((0.05 * mid).to_radians());
    assert!(head_rotation.angle_between(expect) < 1e-6);
    assert_eq!(f.counts.samples_in_fixations, 60);
    assert!((f.counts.total_duration_s - 58.0 / RATE).abs() < 1e-12);
}

#[test]
fn subjects_are_detected_separately_and_params_are_checked() {
    // Two subjects interleaved row by row: each one's samples form a fixation.
    let one = recording(&two_fixations());
    let mut rec = Recording {
        subjects: vec!["A".into(), "B".into()],
        samples: Vec::new(),
        stimuli: Vec::new(),
    };
    for s in &one.samples {
        rec.samples.push(s.clone());
        rec.samples.push(GazeSample {
            subject: 1,
            ..s.clone()
        });
    }
    let f = detect(&rec, Detector::Ivt);
    let per: Vec<u32> = f.recording.samples.iter().map(|s| s.subject).collect();
    assert_eq!(per, vec![0, 0, 1, 1]);
    assert_eq!(
        f.fixations[2].first, 1,
        "positions in the interleaved recording"
    );
    let bad = FixationParams {
        velocity_threshold_deg_s: 0.0,
        ..FixationParams::new(Detector::Ivt)
    };
    assert!(bad.check().unwrap_err().contains("velocity threshold"));
    assert!(FixationParams::new(Detector::Idt).check().is_ok());
}
