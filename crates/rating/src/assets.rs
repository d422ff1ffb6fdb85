//! The study page's files, compiled in from `crates/rating/assets/`; the WebGL helper `gl.js`
//! it shares with the viewer is served from meshgaze-web's own assets.

use meshgaze_web::assets::Asset;

/// Name, content type and contents of the study page's own assets.
pub(crate) const ASSETS: [Asset; 3] = [
    (
        "study.html",
        "text/html; charset=utf-8",
        include_str!("../assets/study.html"),
    ),
    (
        "study.css",
        "text/css; charset=utf-8",
        include_str!("../assets/study.css"),
    ),
    (
        "study.js",
        "text/javascript; charset=utf-8",
        include_str!("../assets/study.js"),
    ),
];
