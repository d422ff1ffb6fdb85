//! The live viewer in headless Chromium: `meshgaze live` serves the viewer of meshgaze-web over
//! its running hits; streaming a recording recolours the sphere (pixels that were all the
//! colormap's zero turn to its upper colours) and the status line shows the coverage.
//! Screenshots before and after go to `target/web-screenshots/`. Skipped, with a note, where
//! Chromium or chromedriver is absent.

mod common;
mod live_support;
#[path = "../../web/tests/support/mod.rs"]
mod web_support;

use std::time::{Duration, Instant};

use live_support::{binary_records, live_on, recorded, send_udp};
use serde_json::json;
use web_support::browser::Browser;

#[test]
fn streamed_samples_recolour_the_live_viewer() {
    let Some(browser) = Browser::start() else {
        return;
    };
    let dir = tempfile::tempdir().expect("a temporary folder");
    let d = dir.path();
    let [mesh, rec, scene] = recorded(d, 4, "4", "3", "2");
    let out = d.join("live");
    let live = live_on(&mesh, &scene, &out, &["--snapshot-every", "0"]);
    browser.open(&format!("http://{}/?lit=0&face=1", live.http));
    browser.js("return meshgaze.ready.then(() => true);");
    // The background (a corner) and jet's zero: all there is before any sample.
    let bg = browser.pixel(3.0, 3.0);
    let zero = json!([0, 0, 128]);
    let other = |b: &Browser| {
        b.js(&format!("return meshgaze.countOther([{:?}, {zero}]);", bg))
            .as_i64()
            .expect("a count")
    };
    let before = other(&browser);
    let shot = browser.screenshot("live-before");
    eprintln!("screenshot {}", shot.display());
    send_udp(live.udp, &binary_records(&rec));
    let n = live.wait_accepted(binary_records(&rec).len() as u64)["accepted"].clone();
    // Two more updates of the page after every sample was cast.
    let updates = browser
        .js("return meshgaze.liveUpdates;")
        .as_i64()
        .unwrap_or(0);
    let start = Instant::now();
    while browser
        .js("return meshgaze.liveUpdates;")
        .as_i64()
        .unwrap_or(0)
        < updates + 2
    {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the page stopped updating"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let after = other(&browser);
    let status = browser.js("return document.getElementById('status').textContent;");
    let shot = browser.screenshot("live-after");
    eprintln!(
        "screenshot {}; {before} then {after} coloured pixels; {status}",
        shot.display()
    );
    assert!(
        after > before + 2000,
        "{before} then {after} pixels off the zero colour"
    );
    let text = status.as_str().unwrap_or("");
    assert!(
        text.contains(&format!("{n} samples")) && text.contains("coverage"),
        "{text}"
    );
    drop(browser);
    live.stop();
}
