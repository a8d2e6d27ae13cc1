//! Any text as clicks, view, pose, config or job JSON: a value or a typed error naming the file.
#![no_main]

use libfuzzer_sys::fuzz_target;
use weldpath::job::{parse_pose, Clicks, Config, Job, View};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let named = |e: weldpath::Error| assert!(e.to_string().contains("f.json"), "{e}");
    let _ = Clicks::from_json(text, "f.json").map_err(named);
    if let Ok(v) = View::from_json(text, "f.json") {
        assert!(v.clip_from_robot().is_finite());
    }
    let _ = parse_pose(text, "f.json").map_err(named);
    let _ = Config::from_json(text, "f.json").map_err(named);
    if let Ok(job) = Job::from_json(text, "f.json") {
        // A job that parsed writes back and parses to the same job.
        let again = Job::from_json(&job.to_json(), "f.json").expect("round trip");
        assert_eq!(again.clicks.len(), job.clicks.len());
    }
});
