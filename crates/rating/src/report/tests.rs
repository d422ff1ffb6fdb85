//! The report's statistics against values worked out by hand and against SciPy 1.17.1 (the
//! call that gave each constant is in the comment beside it), its boundary cases and
//! properties, and the database reader.

use std::path::Path;

use proptest::prelude::*;

use super::fixture::{write_db, RawAnswer};
use super::stats::*;
use super::*;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1e-300)
}

#[test]
fn sign_test_by_hand() {
    // 9 positive, 3 negative, 2 zeros (dropped): p = 2 P(X <= 3), X ~ Bin(12, 1/2)
    // = 2 (1 + 12 + 66 + 220) / 4096 = 598 / 4096 = 0.14599609375.
    let mut x = vec![0.5; 9];
    x.extend([-0.2; 3]);
    x.extend([0.0; 2]);
    let t = sign_test(&x);
    assert_eq!((t.positive, t.negative, t.zeros, t.n), (9, 3, 2, 12));
    assert_eq!(t.p, 0.14599609375);
    // scipy.stats.binomtest(30, 100, 0.5).pvalue
    let mut y = vec![0.1; 30];
    y.extend([-0.1; 70]);
    assert!(close(sign_test(&y).p, 7.85013964559367e-05, 1e-12));
    // scipy.stats.binomtest(480, 1000).pvalue (direct sum) and binomtest(520, 1100).pvalue
    // (log-space sum, past BINOMIAL_DIRECT_MAX_N).
    for (k, n, want) in [
        (480, 1000, 0.2174482932041415),
        (520, 1100, 0.0752055336026395),
    ] {
        let mut y = vec![0.3; k];
        y.extend(vec![-0.3; n - k]);
        assert!(
            close(sign_test(&y).p, want, 1e-11),
            "{n}: {}",
            sign_test(&y).p
        );
    }
    // Balanced: p = 1; far from balanced at large n: tiny but not 0.
    assert_eq!(sign_test(&[0.1, -0.1]).p, 1.0);
    // 1000 positive: p = 2 * 2^-1000, near the bottom of f64's normal range, still exact.
    let p = sign_test(&[1.0; 1000]).p;
    assert!(close(p, 2f64.powi(-999), 1e-10), "{p}");
}

#[test]
fn signed_rank_distribution_by_hand() {
    // n = 3: subset sums of {1, 2, 3} are 0 1 2 3 3 4 5 6, so P(W+ <= 3) = 5/8, P(W+ <= 0) = 1/8.
    assert_eq!(signed_rank_cdf(3, 3), 5.0 / 8.0);
    assert_eq!(signed_rank_cdf(3, 0), 1.0 / 8.0);
    assert_eq!(signed_rank_cdf(3, 6), 1.0);
    let (r, groups) = average_ranks(&[0.3, 0.1, 0.3, 0.2, 0.3]);
    assert_eq!(r, [4.0, 1.0, 4.0, 2.0, 4.0]);
    assert_eq!(groups, [1, 1, 3]);
}

#[test]
fn wilcoxon_exact_on_a_tie_free_set() {
    // |x| are distinct, ranks 1..10; the negatives -0.1 and -0.3 have ranks 2 and 6, so
    // W- = 8, W+ = 55 - 8 = 47. Subsets of {1..10} with sum <= 8: 1 1 1 2 2 3 4 5 6 for sums
    // 0..8, 25 in all, so p = 2 * 25 / 1024 = 0.048828125.
    // scipy.stats.wilcoxon(x, method='exact') -> statistic 8.0, pvalue 0.048828125.
    let x = [0.05, -0.1, 0.15, 0.2, 0.25, -0.3, 0.35, 0.4, 0.45, 0.5];
    let w = wilcoxon(&x);
    assert_eq!(
        (w.n, w.zeros, w.w_plus, w.w_minus, w.ties),
        (10, 0, 47.0, 8.0, false)
    );
    assert_eq!(w.method, WilcoxonMethod::Exact);
    assert_eq!(w.p, 0.048828125);
    // x_i = i / 21, negative for i = 4, 8, .., 20: W- = 4 + 8 + 12 + 16 + 20 = 60.
    // scipy.stats.wilcoxon(x, method='exact') -> statistic 60.0, pvalue 0.09730720520019531.
    let x: Vec<f64> = (1..=20)
        .map(|i| f64::from(i) / 21.0 * if i % 4 == 0 { -1.0 } else { 1.0 })
        .collect();
    let w = wilcoxon(&x);
    assert_eq!((w.w_minus, w.method), (60.0, WilcoxonMethod::Exact));
    assert!(close(w.p, 0.09730720520019531, 1e-14));
}

#[test]
fn wilcoxon_normal_with_ties_and_continuity() {
    // Zeros dropped (2), n = 12. |x| ranks: 0.1 -> 1; 0.25 (x4) -> 3.5; 0.5 (x3) -> 7;
    // 0.75 (x2) -> 9.5; 1.0 (x2) -> 11.5. W+ = 7 + 7 + 3 * 3.5 + 2 * 9.5 + 11.5 + 1 = 56,
    // W- = 7 + 3.5 + 11.5 = 22.
    let x = [
        0.5, 0.5, -0.5, 0.25, 0.25, 0.25, -0.25, 0.75, 0.75, 1.0, -1.0, 0.1, 0.0, 0.0,
    ];
    let w = wilcoxon(&x);
    assert_eq!(
        (w.n, w.zeros, w.w_plus, w.w_minus, w.ties),
        (12, 2, 56.0, 22.0, true)
    );
    assert_eq!(w.method, WilcoxonMethod::Normal);
    // E = 12 * 13 / 4 = 39; Var = 12 * 13 * 25 / 24 - (60 + 24 + 6 + 6) / 48 = 162.5 - 2;
    // z = (|56 - 39| - 0.5) / sqrt(160.5); p = 2 (1 - Phi(z)) = erfc(z / sqrt 2).
    let z = 16.5 / 160.5f64.sqrt();
    assert!(close(w.z.unwrap_or(f64::NAN), z, 1e-14));
    assert!(close(w.p, libm::erfc(z / std::f64::consts::SQRT_2), 1e-14));
    // scipy.stats.wilcoxon(x, zero_method='wilcox', correction=True, method='approx')
    // -> pvalue 0.19277759410321904, zstatistic -1.3024061126403663 (its sign follows min(W+, W-)).
    assert!(close(w.p, 0.19277759410321904, 1e-12));
    assert!(close(w.z.unwrap_or(f64::NAN), 1.3024061126403663, 1e-12));
    // More than 50 untied scores also go to the normal approximation.
    let many: Vec<f64> = (1..=60)
        .map(|i| f64::from(i) / 60.0 * if i % 3 == 0 { -1.0 } else { 1.0 })
        .collect();
    assert_eq!(wilcoxon(&many).method, WilcoxonMethod::Normal);
}

#[test]
fn kde_against_scipy_and_a_direct_sum() {
    // h = 0.9 min(sd, IQR / 1.34) n^(-1/5) with NumPy's std(ddof=1) and percentile.
    let x = [-0.2, -0.1, 0.0, 0.05, 0.1, 0.3];
    let h = silverman_bandwidth(&x);
    assert!(close(h, 0.07627124337339065, 1e-13));
    let kde = Kde::new(&x, h);
    // scipy.stats.gaussian_kde(x, bw_method=h / x.std(ddof=1))([-0.25, 0.0, 0.1, 0.4]); far
    // from the ends, the reflected kernels add less than 1e-30 here.
    let scipy = [
        0.8336971072453535,
        2.341509296234881,
        2.0004381280799124,
        0.3694845821899386,
    ];
    for (at, want) in [-0.25, 0.0, 0.1, 0.4].into_iter().zip(scipy) {
        assert!(
            close(kde.density(at), want, 1e-12),
            "{at}: {} vs {want}",
            kde.density(at)
        );
    }
    // Near the ends the mirror images count: a direct sum over x_i, -2 - x_i and 2 - x_i.
    let edge = [-0.98, -0.9, 0.95, 1.0];
    let kde = Kde::new(&edge, 0.1);
    let phi = |u: f64| (-0.5 * u * u).exp() / (2.0 * std::f64::consts::PI).sqrt();
    for at in [-1.0, -0.95, 0.0, 0.97, 1.0] {
        let direct: f64 = edge
            .iter()
            .flat_map(|&p| [p, -2.0 - p, 2.0 - p])
            .map(|c| phi((at - c) / 0.1))
            .sum::<f64>()
            / (4.0 * 0.1);
        assert!(close(kde.density(at), direct, 1e-14), "{at}");
    }
    assert_eq!(kde.density(1.01), 0.0);
    // Reflection keeps the mass on [-1, 1]: the trapezoid rule over the grid gives 1.
    let g = kde.grid(KDE_GRID);
    let step = 2.0 / KDE_GRID as f64;
    let mass: f64 = g.windows(2).map(|w| (w[0].1 + w[1].1) / 2.0 * step).sum();
    assert!((mass - 1.0).abs() < 1e-6, "{mass}");
}

#[test]
fn kde_mode_of_a_bimodal_set() {
    // Three scores around -0.55 and five around 0.5: the higher peak is at 0.5.
    let x = [-0.6, -0.55, -0.5, 0.4, 0.45, 0.5, 0.55, 0.6];
    let kde = Kde::new(&x, 0.08);
    let mode = kde.mode(KDE_GRID);
    assert!((mode - 0.5).abs() < 0.01, "{mode}");
    // The other bump is a local maximum below it.
    assert!(kde.density(-0.55) > kde.density(-0.25) && kde.density(-0.55) < kde.density(mode));
}

#[test]
fn summary_and_shares_by_hand() {
    // Inside the closed [0.30, 0.65]: 0.3, 0.5 and 0.65; outside: 0.29, 0.66, -0.4.
    let x = [0.3, 0.65, 0.29, 0.66, 0.5, -0.4];
    let s = Summary::new(&x, DEFAULT_INTERVAL);
    assert_eq!(s.share_interval, 0.5);
    assert_eq!(
        (s.share_positive, s.share_negative, s.share_zero),
        (5.0 / 6.0, 1.0 / 6.0, 0.0)
    );
    assert!(close(s.mean, 2.0 / 6.0, 1e-14));
    // Sorted: -0.4 0.29 0.3 0.5 0.65 0.66; median (0.3 + 0.5) / 2.
    assert!(close(s.median, 0.4, 1e-14));
    let ss: f64 = x.iter().map(|v| (v - 2.0 / 6.0).powi(2)).sum();
    assert!(close(s.sd, (ss / 5.0).sqrt(), 1e-14));
    assert_eq!(
        histogram(&[-1.0, -0.95, 0.0, 0.05, 1.0, 0.999], 20)[..1],
        [2]
    );
    assert_eq!(histogram(&[1.0, 0.999], 20)[19], 2);
    assert_eq!(histogram(&[0.0, 0.05], 20)[10], 2);
}

#[test]
fn all_zeros_and_all_positive() {
    let zeros = [0.0; 6];
    let (t, w) = (sign_test(&zeros), wilcoxon(&zeros));
    assert_eq!((t.n, t.zeros, t.p), (0, 6, 1.0));
    assert_eq!(
        (w.n, w.zeros, w.p, w.method),
        (0, 6, 1.0, WilcoxonMethod::None)
    );
    assert_eq!(silverman_bandwidth(&zeros), FALLBACK_BANDWIDTH);
    assert_eq!(Kde::silverman(&zeros).mode(KDE_GRID), 0.0);
    assert_eq!(Summary::new(&zeros, DEFAULT_INTERVAL).share_zero, 1.0);
    // Eight positive: sign p = 2 / 2^8; W- = 0, so the exact p is 2 P(W+ <= 0) = 2 / 2^8 too.
    let pos = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8];
    assert_eq!(sign_test(&pos).p, 0.0078125);
    let w = wilcoxon(&pos);
    assert_eq!((w.w_plus, w.w_minus, w.p), (36.0, 0.0, 0.0078125));
}

#[test]
fn bootstrap_is_seeded_and_clustered() {
    let b = Bootstrap {
        replicates: 500,
        confidence: 0.9,
        seed: 3,
    };
    let x: Vec<f64> = (0..40).map(|i| (f64::from(i) / 20.0 - 1.0) * 0.9).collect();
    let a = b.over_answers(&x, DEFAULT_INTERVAL);
    assert_eq!(a, b.over_answers(&x, DEFAULT_INTERVAL));
    assert_ne!(
        a,
        Bootstrap { seed: 4, ..b }.over_answers(&x, DEFAULT_INTERVAL)
    );
    let [lo, hi] = a.mean.unwrap_or([f64::NAN; 2]);
    assert!(lo < mean(&x) && mean(&x) < hi, "{lo} {hi}");
    // One rater: no interval over raters. Raters who each answer the same: a zero-width one.
    assert_eq!(
        b.over_raters(std::slice::from_ref(&x), DEFAULT_INTERVAL)
            .mean,
        None
    );
    let same = vec![vec![0.2, 0.4]; 5];
    let r = b
        .over_raters(&same, DEFAULT_INTERVAL)
        .mean
        .unwrap_or([f64::NAN; 2]);
    assert!(close(r[0], 0.3, 1e-12) && close(r[1], 0.3, 1e-12));
    assert_eq!(b.group_mean(&[0.5], 0), None);
}

fn answers(n: usize) -> Vec<(String, String, bool, f64)> {
    (0..n)
        .map(|i| {
            let raw = ((i * 37 % 21) as f64 - 10.0) / 10.0;
            (
                format!("r{}", i % 4),
                format!("mesh{}#{}", i % 3, i / 12),
                i % 2 == 0,
                raw,
            )
        })
        .collect()
}

fn db_with(dir: &Path, rows: &[(String, String, bool, f64)], config: &str) -> std::path::PathBuf {
    let path = dir.join("study.sqlite");
    let raw: Vec<RawAnswer> = rows
        .iter()
        .map(|(rater, trial, a_on_left, raw)| RawAnswer {
            rater,
            trial,
            a_on_left: *a_on_left,
            raw: *raw,
        })
        .collect();
    write_db(&path, config, &raw)
        .map(drop)
        .unwrap_or_else(|e| panic!("{e}"));
    path
}

const CONFIG: &str = r#"{"methods": ["VCS + HCD", "SRS + Euclidean"], "interval": [0.25, 0.75]}"#;

#[test]
fn loads_corrected_scores_and_writes_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let rows = answers(36);
    let path = db_with(dir.path(), &rows, CONFIG);
    let data = load(&path).unwrap();
    assert_eq!(
        data.methods,
        ["VCS + HCD".to_string(), "SRS + Euclidean".to_string()]
    );
    assert_eq!(data.interval, Some([0.25, 0.75]));
    for (a, (_, _, a_on_left, raw)) in data.answers.iter().zip(&rows) {
        assert_eq!(a.corrected, if *a_on_left { -raw } else { *raw });
    }
    let report = build(&data, &path, &ReportParams::default()).unwrap();
    assert_eq!(
        (report.answers, report.raters, report.meshes, report.trials),
        (36, 4, 3, 9)
    );
    assert_eq!(report.parameters.interval_source, "config");
    let flag = ReportParams {
        interval: Some([0.1, 0.2]),
        ..ReportParams::default()
    };
    assert_eq!(
        build(&data, &path, &flag)
            .unwrap()
            .parameters
            .interval_source,
        "flag"
    );
    assert_eq!(report.per_mesh.iter().map(|g| g.n).sum::<usize>(), 36);
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    write(&report, &out).unwrap();
    let png = image::open(out.join("scores.png")).unwrap().to_rgb8();
    assert_eq!(png.dimensions(), (960, 600));
    // The KDE's red and the equality line's black are drawn.
    assert!(png.pixels().any(|p| p.0 == [200, 40, 30]));
    let svg = std::fs::read_to_string(out.join("scores.svg")).unwrap();
    assert!(svg.contains("<polyline") && svg.contains("VCS + HCD better -&gt;"));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["answers"], 36);
    assert!(std::fs::read_to_string(out.join("report.md"))
        .unwrap()
        .contains("![scores](scores.png)"));
}

#[test]
fn refuses_bad_databases_with_the_row_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = db_with(dir.path(), &answers(5), CONFIG);
    let conn = rusqlite::Connection::open(&path).unwrap();
    // Each change is undone by the next line's `undo` before the following one.
    let cases = [
        (
            "UPDATE answers SET corrected = -corrected WHERE id = 3",
            "UPDATE answers SET corrected = -corrected WHERE id = 3",
            "answer id 3 (rater 'r2', trial 'mesh2#0'): corrected = ",
        ),
        (
            "UPDATE answers SET right_method = 'B' WHERE id = 2",
            "UPDATE answers SET right_method = 'A' WHERE id = 2",
            "answer id 2 (rater 'r1', trial 'mesh1#0'): both sides show method B",
        ),
        (
            "UPDATE answers SET left_method = 'C' WHERE id = 2",
            "UPDATE answers SET left_method = 'B' WHERE id = 2",
            "side 'C' is neither 'A' nor 'B'",
        ),
        (
            "UPDATE answers SET mesh = 'cow' WHERE id = 5",
            "UPDATE answers SET mesh = 'mesh1' WHERE id = 5",
            "answer id 5 (rater 'r0', trial 'mesh1#0'): mesh 'cow' but the trial's mesh is 'mesh1'",
        ),
        (
            "UPDATE study SET value = '2' WHERE key = 'schema_version'",
            "UPDATE study SET value = '1' WHERE key = 'schema_version'",
            "schema_version 2, this meshgaze reads 1",
        ),
    ];
    for (change, undo, want) in cases {
        conn.execute(change, []).unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(e.contains(want), "{change}: {e}");
        conn.execute(undo, []).unwrap();
        assert!(load(&path).is_ok(), "{undo}");
    }
    conn.execute("DELETE FROM answers", []).unwrap();
    let data = load(&path).unwrap();
    let e = build(&data, &path, &ReportParams::default()).unwrap_err();
    assert!(e.to_string().contains("no answers yet"), "{e}");
    let none = dir.path().join("none.sqlite");
    let e = load(&none).unwrap_err();
    assert!(e.to_string().contains("no such study database"), "{e}");
    assert!(!none.exists());
    for (bad, why) in [
        (r#"{"methods": ["A"]}"#, "two names"),
        (r#"{"methods": ["A", "A"]}"#, "twice"),
        (
            r#"{"methods": ["A", "B"], "interval": [0.7, 0.2]}"#,
            "low < high",
        ),
        (
            r#"{"methods": ["A", "B"], "interval": [0.3, 0.3]}"#,
            "low < high",
        ),
        (r#"{"methods": ["A", "B"], "interval": "x"}"#, "two numbers"),
        ("not json", "expected"),
    ] {
        let e = load::parse_config(bad).unwrap_err();
        assert!(e.contains(why), "{bad}: {e}");
    }
}

fn scores() -> impl Strategy<Value = Vec<f64>> {
    // Steps of 0.05 make ties and zeros common, as with a slider.
    prop::collection::vec((-20i32..=20).prop_map(|k| f64::from(k) / 20.0), 0..80)
}

proptest! {
    #[test]
    fn flipping_polarity_negates_and_swaps(x in scores()) {
        let flipped: Vec<f64> = x.iter().map(|v| -v).collect();
        let (w, wf) = (wilcoxon(&x), wilcoxon(&flipped));
        prop_assert_eq!((w.w_plus, w.w_minus), (wf.w_minus, wf.w_plus));
        prop_assert!((w.p - wf.p).abs() < 1e-12);
        let (s, sf) = (sign_test(&x), sign_test(&flipped));
        prop_assert_eq!((s.positive, s.negative, s.zeros), (sf.negative, sf.positive, sf.zeros));
        prop_assert_eq!(s.p, sf.p);
        if !x.is_empty() {
            prop_assert!((mean(&x) + mean(&flipped)).abs() < 1e-12);
            let m = Summary::new(&x, DEFAULT_INTERVAL).median + Summary::new(&flipped, DEFAULT_INTERVAL).median;
            prop_assert!(m.abs() < 1e-12);
        }
    }

    #[test]
    fn p_values_are_probabilities(x in scores()) {
        for p in [wilcoxon(&x).p, sign_test(&x).p] {
            prop_assert!((0.0..=1.0).contains(&p), "{}", p);
        }
        let w = wilcoxon(&x);
        prop_assert!((w.w_plus + w.w_minus - (w.n * (w.n + 1)) as f64 / 2.0).abs() < 1e-9);
    }
}
