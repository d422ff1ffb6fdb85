//! The Rust metrics against an independent NumPy port of the MIT benchmark's MATLAB code
//! (`scripts/metrics_reference.py`), through the checked-in fixture it wrote: 300 float32
//! values, 30 fixations, 60 negatives with repeats, a mask, and a five-level map full of ties
//! and of values exactly on the thresholds. No Python needed here.

use meshgaze_metrics::{
    auc_judd, auc_with_negatives, cc, evaluate, kl, nss, se, sim, MetricsParams, SaucVariant,
    MATLAB_EPS,
};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn fixture() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/reference.json");
    let text = std::fs::read_to_string(path).expect("the checked-in reference fixture");
    serde_json::from_str(&text).expect("valid JSON")
}

/// Values written from float32 arrays: exact as f32 whatever the last bit of the f64 parse.
fn f32s(v: &Value) -> Vec<f32> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number") as f32)
        .collect()
}

fn u32s(v: &Value) -> Vec<u32> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_u64().expect("an index") as u32)
        .collect()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("the fixture has {key}"))
}

fn check(name: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{name}: {got} (Rust) vs {want} (NumPy reference), difference {}",
        (got - want).abs()
    );
}

#[test]
fn every_metric_matches_the_numpy_reference() {
    let fx = fixture();
    assert_eq!(num(&fx, "eps"), MATLAB_EPS);
    let (p, t) = (f32s(&fx["pred"]), f32s(&fx["truth"]));
    let (fix, neg) = (u32s(&fx["fixations"]), u32s(&fx["negatives"]));
    assert_eq!((p.len(), t.len(), fix.len(), neg.len()), (300, 300, 30, 60));
    let e = &fx["expected"];
    check("cc", cc(&p, &t).unwrap(), num(e, "cc"), TOL);
    check("kl", kl(&p, &t, MATLAB_EPS).unwrap(), num(e, "kl"), TOL);
    check("sim", sim(&p, &t).unwrap(), num(e, "sim"), TOL);
    check("se", se(&p, &t).unwrap(), num(e, "se"), TOL);
    check("nss", nss(&p, &fix).unwrap(), num(e, "nss"), TOL);
    check(
        "auc_judd",
        auc_judd(&p, &fix).unwrap(),
        num(e, "auc_judd"),
        TOL,
    );
    for step in ["0.1", "0.05", "0.25"] {
        let s: f64 = step.parse().unwrap();
        check(
            &format!("auc_with_negatives step {step}"),
            auc_with_negatives(&p, &fix, &neg, s).unwrap(),
            num(&e["auc_with_negatives"], step),
            TOL,
        );
    }

    // evaluate() gives the same numbers; its random AUCs estimate the same expectation as the
    // reference's (another generator, so only to within the spread of a 100-split mean,
    // about 0.004 here).
    let params = MetricsParams {
        judd_jitter: false,
        ..Default::default()
    };
    let s = evaluate(&p, &t, &fix, Some(&neg), None, &params).unwrap();
    for (name, got, key) in [
        ("cc", s.cc, "cc"),
        ("kl", s.kl, "kl"),
        ("sim", s.sim, "sim"),
        ("se", s.se, "se"),
        ("nss", s.nss, "nss"),
        ("auc_judd", s.auc_judd, "auc_judd"),
    ] {
        check(name, got, num(e, key), TOL);
    }
    assert_eq!(s.sauc_variant, SaucVariant::Shuffled);
    check(
        "auc_borji",
        s.auc_borji,
        num(e, "auc_borji_numpy_rng"),
        0.025,
    );
    check("sauc", s.sauc, num(e, "auc_shuffled_numpy_rng"), 0.025);
}

#[test]
fn masked_scores_match_the_reference_on_the_masked_locations() {
    let fx = fixture();
    let (p, t) = (f32s(&fx["pred"]), f32s(&fx["truth"]));
    let fix = u32s(&fx["fixations"]);
    let mask: Vec<bool> = fx["mask"]
        .as_array()
        .expect("an array")
        .iter()
        .map(|b| b.as_bool().expect("a bool"))
        .collect();
    let params = MetricsParams {
        judd_jitter: false,
        ..Default::default()
    };
    let s = evaluate(&p, &t, &fix, None, Some(&mask), &params).unwrap();
    let m = &fx["masked"];
    for (name, got) in [
        ("cc", s.cc),
        ("kl", s.kl),
        ("sim", s.sim),
        ("se", s.se),
        ("nss", s.nss),
        ("auc_judd", s.auc_judd),
    ] {
        check(name, got, num(m, name), TOL);
    }
    assert_eq!(s.evaluated, mask.iter().filter(|&&b| b).count());
    assert_eq!(
        s.fixations + s.fixations_outside_mask,
        fix.len(),
        "every fixation is inside or outside"
    );
}

#[test]
fn ties_and_values_on_thresholds_match_the_reference() {
    let fx = fixture();
    let p = f32s(&fx["pred_ties"]);
    let (fix, neg) = (u32s(&fx["fixations"]), u32s(&fx["negatives"]));
    let mut levels: Vec<f32> = p.clone();
    levels.sort_by(f32::total_cmp);
    levels.dedup();
    assert!(levels.len() <= 5, "{levels:?}");
    let t = &fx["ties"];
    check(
        "auc_judd (ties)",
        auc_judd(&p, &fix).unwrap(),
        num(t, "auc_judd"),
        TOL,
    );
    for step in ["0.1", "0.05", "0.25"] {
        let s: f64 = step.parse().unwrap();
        check(
            &format!("auc_with_negatives (ties) step {step}"),
            auc_with_negatives(&p, &fix, &neg, s).unwrap(),
            num(&t["auc_with_negatives"], step),
            TOL,
        );
    }
}
