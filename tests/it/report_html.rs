//! `report.html` opened in headless Chromium, as a person would open it: every image of the
//! page loads (plots, a gallery contact sheet, all inlined), the console shows no error, and a
//! screenshot of the whole page is taken (printed path). A page with a missing image is checked
//! the same way first, so that the check is seen to catch one. Needs Debian's `chromium`
//! (scripts/setup installs it where apt works); skipped with a message without it.

use super::browser::{Browser, check_page};
use kinect_grasp::camera::RgbImage;
use kinect_grasp::task::FailureStage;
use kinect_grasp::trials::html::{self, GalleryEntry, Page, Picture};
use kinect_grasp::trials::{ObjectRecord, TrialRecord, report};
use std::collections::BTreeMap;
use std::path::Path;

fn object(name: &str, x: f64, y: f64, ok: bool) -> ObjectRecord {
    ObjectRecord {
        name: name.into(),
        kind: if name.starts_with("cookie") { "box" } else { "cylinder" }.into(),
        x,
        y,
        yaw_deg: 60.0,
        in_bin: ok,
        failure_stage: (!ok).then_some(FailureStage::Unreachable),
        reason: (!ok).then(|| "ik: no IK solution of the goal pose within the joint limits".to_string()),
        detection_error_m: Some(0.0008),
        tcp_error_grasp_m: ok.then_some(0.0002),
        tcp_error_throw_m: ok.then_some(0.001),
        carry_slip_m: ok.then_some(0.0004),
        lift_shift_m: ok.then_some(0.013),
        planning_ms: vec![12.0, 30.0],
        planners: vec!["workspace".into(), "workspace".into()],
        grasps: vec![],
        rejected: vec![],
        cause: None,
    }
}

/// A batch of 12 trials, every third failed, as `TrialRecord`s read from a results file.
fn records() -> Vec<TrialRecord> {
    (0..12u64)
        .map(|i| {
            let ok = i % 3 != 1;
            let x = -0.78 + 0.015 * i as f64;
            let objects =
                vec![object("cookie_box_0", x, -0.2 + 0.03 * i as f64, ok), object("chips_can_1", x, 0.1, true)];
            let line = serde_json::json!({
                "trial": i, "seed": 1000 + i, "success": ok,
                "failure_stage": if ok { None } else { Some("unreachable") },
                "objects": objects, "unexpected_contacts": 0, "sim_time_s": 60.0, "wall_time_s": 20.0 + i as f64,
            });
            serde_json::from_value(line).expect("a record")
        })
        .collect()
}

/// A gallery entry with a contact sheet of flat tiles and a clip written beside the page.
fn gallery(dir: &Path, trial: u64) -> GalleryEntry {
    let tile = |c: u8| RgbImage { width: 160, height: 120, data: vec![c; 160 * 120 * 3] };
    let tiles: Vec<(RgbImage, Vec<String>)> =
        (0..4).map(|k| (tile(60 * k as u8), vec![format!("t = {k}.0 s")])).collect();
    let sheet = kinect_grasp::viz::overlay::contact_sheet(&tiles, 4);
    std::fs::create_dir_all(dir.join("gallery")).expect("gallery dir");
    let frames: Vec<RgbImage> = tiles.into_iter().map(|t| t.0).collect();
    kinect_grasp::viz::gif::write_gif(&dir.join(format!("gallery/trial-{trial}.gif")), &frames, 4).expect("clip");
    GalleryEntry {
        trial,
        sheet: Some(Picture {
            caption: "frames before the failure".into(),
            bytes: kinect_grasp::viz::png_bytes(&sheet).expect("png"),
        }),
        clip: Some(format!("gallery/trial-{trial}.gif")),
        note: "Replayed: cookie_box_0 (unreachable).".into(),
    }
}

#[test]
fn report_html_loads_every_image_without_console_errors_in_chromium() {
    let mut browser = match Browser::launch() {
        Ok(b) => b,
        Err(why) => {
            println!("skipped: the report page was not opened in a browser: {why}");
            return;
        }
    };
    let dir = std::env::temp_dir().join(format!("kg-report-html-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");

    // the check itself: a missing image is seen as not loaded, and as an error
    let broken = dir.join("broken.html");
    std::fs::write(&broken, "<!DOCTYPE html><html><body><img src=\"missing.png\" alt=\"x\"></body></html>")
        .expect("write");
    let c = check_page(&mut browser, &format!("file://{}", broken.display()), 800).expect("broken page opens");
    assert_eq!(c.images.len(), 1);
    assert!(!c.images[0].1, "a missing image reads as not loaded: {:?}", c.images);
    assert!(!c.errors.is_empty(), "a missing image is a console error");

    let records = records();
    let summary = report::summarise(&records, " --spec hard.toml");
    let plots = report::write_plots(&dir, "", &records, &summary).expect("plots");
    let mut entries = BTreeMap::new();
    entries.insert(1, gallery(&dir, 1));
    let page = Page {
        header: None,
        summary: &summary,
        records: &records,
        plots: html::pictures(&plots).expect("plots read"),
        gallery: entries,
        gallery_command: "kinect-grasp report r.jsonl --gallery 5".into(),
    };
    let path = dir.join("report.html");
    html::write(&path, &page).expect("page");

    let c = check_page(&mut browser, &format!("file://{}", path.display()), 1400).expect("report opens");
    assert_eq!(c.images.len(), plots.len() + 1, "the plots and one contact sheet: {:?}", c.images);
    for (src, loaded, width) in &c.images {
        assert!(*loaded && *width > 100, "image {src}… did not load ({width} px)");
    }
    assert!(c.errors.is_empty(), "console errors: {:?}", c.errors);
    let shot = dir.join("report.png");
    std::fs::write(&shot, &c.screenshot).expect("screenshot");
    let img = image::load_from_memory(&c.screenshot).expect("the screenshot is a PNG").to_rgb8();
    assert!(img.width() >= 1400 && img.height() > 2000, "the whole page: {}x{}", img.width(), img.height());
    let distinct: std::collections::HashSet<[u8; 3]> = img.pixels().step_by(97).map(|p| p.0).collect();
    assert!(distinct.len() > 50, "the page drew its pictures ({} colours)", distinct.len());
    // kept for a person to look at: target/report_html.png
    let kept = super::common::root().join("target/report_html.png");
    std::fs::rename(&shot, &kept).or_else(|_| std::fs::copy(&shot, &kept).map(|_| ())).expect("keep the screenshot");
    let _ = std::fs::remove_dir_all(&dir);
    println!("report.html screenshot: {}", kept.display());
}
