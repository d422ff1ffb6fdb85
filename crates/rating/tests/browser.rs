//! The rater study's page end to end in headless Chromium, driven over WebDriver
//! (`chromedriver`, the driver of meshgaze-web's browser tests): three synchronized views, the
//! slider and submit, and resuming after a reload. Screenshots go to `target/web-screenshots/`.
//! Skipped, with a note, where `/usr/bin/chromium` is absent.

mod rater;
// The HTTP client and browser driver of meshgaze-web's tests, shared rather than copied.
#[path = "../../web/tests/support/mod.rs"]
mod support;

use meshgaze_rating::db::{read_answers, Side};
use meshgaze_rating::server::start;
use meshgaze_rating::trials::{presentations, rater_seed};
use serde_json::{json, Value};
use support::browser::Browser;

/// The study page: three synchronized views, the slider and submit store one row with the
/// polarity the server assigned, and a reload resumes at the next trial.
#[test]
fn the_study_keeps_three_cameras_in_step_stores_one_answer_and_resumes() {
    let Some(browser) = Browser::start() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let config = rater::write_study(dir.path(), 3, 1);
    let seed = config.seed;
    let db = dir.path().join("study.sqlite");
    let server = start(config, &db, "127.0.0.1:0".parse().unwrap()).unwrap();
    let base = format!("http://{}/", server.addr());
    browser.open(&base);
    browser.js("return study.ready.then(() => true);");
    assert_eq!(
        browser.js("return document.getElementById('login').hidden;"),
        json!(false),
        "a new browser is asked for its id"
    );
    browser.js("document.getElementById('rater').value = 'P01'; \
         document.getElementById('login-form').requestSubmit(); return true;");
    assert_eq!(
        browser.js("return study.ready.then(() => study.position());"),
        json!(1)
    );
    // Which side method A is on, from the server's seeded assignment (not from the page).
    let first = presentations(rater_seed(seed, "P01"), 3)[0];
    // Looking along -z with y up, the reference (1 on x > 0) is red on the right of the
    // centre view; A is the reference, B its mirror image.
    browser.js("study.setCamera({yaw: 0, pitch: 0}); return true;");
    let size = browser
        .js("const c = document.getElementById('canvas'); return [c.clientWidth, c.clientHeight];");
    let (w, h) = (size[0].as_f64().unwrap(), size[1].as_f64().unwrap());
    let red_on_right = |view: f64| {
        let (cx, cy, r) = ((2.0 * view + 1.0) * w / 6.0, h / 2.0, 0.12 * h);
        let [right, left] = [cx + r, cx - r].map(|x| {
            let v = browser.js(&format!("return study.pixel({x}, {cy});"));
            (v[0].as_i64().unwrap(), v[2].as_i64().unwrap())
        });
        let reddish = |(r, b): (i64, i64)| r > b + 40;
        let bluish = |(r, b): (i64, i64)| b > r + 40;
        assert!(
            (reddish(right) && bluish(left)) || (bluish(right) && reddish(left)),
            "view {view}: right {right:?}, left {left:?}"
        );
        reddish(right)
    };
    assert!(red_on_right(1.0), "the reference in the centre");
    assert_eq!(
        red_on_right(0.0),
        first.a_left,
        "left view: A where the server put it"
    );
    assert_eq!(red_on_right(2.0), !first.a_left, "right view");
    browser.screenshot("study-trial");
    // Dragging any one view turns all three cameras alike.
    let rect = browser.js(
        "const r = document.getElementById('canvas').getBoundingClientRect(); \
         return [r.left, r.top];",
    );
    let (left, top) = (rect[0].as_f64().unwrap(), rect[1].as_f64().unwrap());
    let yaw = |v: &Value, i: usize| v[i]["yaw"].as_f64().unwrap();
    for view in [0.0, 2.0, 1.0] {
        let before = browser.js("return study.cameras();");
        let x = left + (2.0 * view + 1.0) * w / 6.0;
        browser.drag(x as i64, (top + h / 2.0) as i64, 80);
        let after = browser.js("return study.cameras();");
        assert!(
            (yaw(&after, 0) - yaw(&before, 0)).abs() > 0.5,
            "dragging view {view} turns the cameras: {before} -> {after}"
        );
        assert!(
            after[0] == after[1] && after[1] == after[2],
            "all three follow view {view}: {after}"
        );
    }
    browser.screenshot("study-turned");
    // Move the slider with the mouse: from its centre (0) towards "right much better".
    assert_eq!(
        browser.js("return document.getElementById('slider').value;"),
        json!("0")
    );
    let s = browser.js(
        "const r = document.getElementById('slider').getBoundingClientRect(); \
         return [r.left, r.top, r.width, r.height];",
    );
    let f = |i: usize| s[i].as_f64().unwrap();
    let (sx, sy) = (f(0) + f(2) / 2.0, f(1) + f(3) / 2.0);
    browser.drag(sx as i64, sy as i64, (0.3 * f(2)) as i64);
    let value: f64 = browser
        .js("return document.getElementById('slider').value;")
        .as_str()
        .and_then(|v| v.parse().ok())
        .unwrap();
    assert!(value > 0.3 && value <= 1.0, "slider moved right: {value}");
    browser.screenshot("study-slider");
    assert_eq!(
        browser.js("document.getElementById('submit').click(); \
             return study.submitted.then(() => study.position());"),
        json!(2)
    );
    let (rows, check) = read_answers(&db).unwrap();
    assert_eq!(check, "ok");
    assert_eq!(rows.len(), 1, "exactly one row");
    let a = &rows[0];
    assert_eq!((a.rater.as_str(), a.raw), ("P01", value));
    assert_eq!(a.trial, format!("ball{}", first.trial));
    assert_eq!(a.left, if first.a_left { Side::A } else { Side::B });
    // Right preferred: positive (A better) exactly where A was on the right.
    assert_eq!(a.corrected, if first.a_left { -value } else { value });
    assert!(a.response_ms > 0, "{}", a.response_ms);
    // A reload (same browser, same cookie) resumes at the next trial, without the login.
    browser.open(&base);
    assert_eq!(
        browser.js("return study.ready.then(() => study.position());"),
        json!(2)
    );
    assert_eq!(
        browser.js("return document.getElementById('login').hidden;"),
        json!(true)
    );
    let shot = browser.screenshot("study-resumed");
    eprintln!("screenshots: {}", shot.display());
    assert_eq!(read_answers(&db).unwrap().0.len(), 1);
}
