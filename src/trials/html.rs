//! `report.html`: a batch's results as one self-contained page, its pictures inlined as data
//! URIs (so the one file can be moved, mailed or attached to a CI run; only the failure clips,
//! GIFs of a few MB, lie beside it and are linked): the summary, the plots, success by object
//! and by table region, and the failed trials, each with its cause, its replay command and,
//! where it was replayed (`report --gallery N`), a contact sheet of its frames before the
//! failure. The page has no script.

use super::identity::BatchHeader;
use super::record::TrialRecord;
use super::report::{Percentiles, ReportError, Summary, planner_counts};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// A picture of the page.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    /// Caption under it.
    pub caption: String,
    /// PNG (or GIF) bytes.
    pub bytes: Vec<u8>,
}

/// What a replay of a failed trial showed.
#[derive(Debug, Clone, PartialEq)]
pub struct GalleryEntry {
    /// The trial's index.
    pub trial: u64,
    /// The frames before the failure, with their caption.
    pub sheet: Option<Picture>,
    /// The clip of those frames, relative to the page.
    pub clip: Option<String>,
    /// What the replay found, in words (the failing object, its time; a replay that did not
    /// repeat the batch's outcome says so).
    pub note: String,
}

/// The page's contents.
#[derive(Debug, Clone)]
pub struct Page<'a> {
    /// The batch's header, where its files have one.
    pub header: Option<&'a BatchHeader>,
    /// The summary of `records`.
    pub summary: &'a Summary,
    /// Every trial.
    pub records: &'a [TrialRecord],
    /// The plots.
    pub plots: Vec<Picture>,
    /// Replays of failed trials, by trial index.
    pub gallery: BTreeMap<u64, GalleryEntry>,
    /// The command that replays the failures for their frames (shown where none was replayed).
    pub gallery_command: String,
}

/// `s` with HTML's special characters escaped.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut o = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                o.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                o.push('=');
            }
        }
    }
    o
}

/// A data URI of picture bytes (PNG, or GIF by its signature).
fn data_uri(bytes: &[u8]) -> String {
    let mime = if bytes.starts_with(b"GIF8") { "image/gif" } else { "image/png" };
    format!("data:{mime};base64,{}", base64(bytes))
}

fn figure(p: &Picture) -> String {
    format!(
        "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>\n",
        data_uri(&p.bytes),
        escape(&p.caption),
        escape(&p.caption)
    )
}

fn pct(k: usize, n: usize) -> String {
    if n == 0 { "–".into() } else { format!("{:.1}%", 100.0 * k as f64 / n as f64) }
}

fn mm(p: &Percentiles) -> String {
    match (p.median, p.p95, p.max) {
        (Some(a), Some(b), Some(c)) => format!("{:.1} / {:.1} / {:.1} mm (n = {})", a * 1e3, b * 1e3, c * 1e3, p.n),
        _ => "n/a".into(),
    }
}

/// A table's rows, `cells` escaped.
fn rows(out: &mut String, rows: &[Vec<String>]) {
    for r in rows {
        out.push_str("<tr>");
        for c in r {
            let _ = write!(out, "<td>{}</td>", escape(c));
        }
        out.push_str("</tr>\n");
    }
}

const STYLE: &str = "body{font-family:sans-serif;margin:1.5em auto;max-width:1400px;color:#222;padding:0 1em}\
h1{font-size:1.6em}h2{margin-top:1.6em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}\
th{background:#f2f2f2}.big{font-size:1.4em}.plots{display:flex;flex-wrap:wrap;gap:12px}\
figure{margin:0}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.9em;color:#555}\
.plots figure img{max-width:660px}.trial{border:1px solid #ccc;border-radius:4px;padding:.5em 1em;margin:1em 0}\
code{background:#f4f4f4;padding:1px 4px}.note{color:#555}.region td{text-align:center;min-width:9em}";

/// The page as HTML.
pub fn render(page: &Page) -> String {
    let s = page.summary;
    let mut o = String::new();
    o.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n");
    let title = match page.header {
        Some(h) => format!("Grasp trials: batch seed {}, {} trials", h.seed, s.n),
        None => format!("Grasp trials: {} trials", s.n),
    };
    let _ = write!(o, "<title>{}</title>\n<style>{STYLE}</style></head><body>\n", escape(&title));
    let _ = writeln!(o, "<h1>{}</h1>", escape(&title));
    if let Some(h) = page.header {
        let spec = h.spec_path.clone().unwrap_or_else(|| "the default spec".into());
        let line = format!(
            "kinect-grasp {} (commit {}), MuJoCo {}, CPU {}; spec: {spec}; stopping rule: {}",
            h.version, h.git_commit, h.mujoco, h.cpu, h.stop
        );
        let _ = writeln!(o, "<p class=\"note\">{}</p>", escape(&line));
    }
    summary_section(&mut o, s);
    if !page.plots.is_empty() {
        o.push_str("<h2>Plots</h2>\n<div class=\"plots\">\n");
        for p in &page.plots {
            o.push_str(&figure(p));
        }
        o.push_str("</div>\n");
    }
    objects_section(&mut o, page.records);
    region_section(&mut o, page.records);
    failures_section(&mut o, page);
    o.push_str(
        "<h2>Slowest trials</h2>\n<table><tr><th>trial</th><th>wall time</th><th>outcome</th><th>replay</th></tr>\n",
    );
    for f in &s.slowest {
        let _ = writeln!(
            o,
            "<tr><td>{}</td><td>{:.1} s</td><td>{}</td><td><code>{}</code></td></tr>",
            f.trial,
            f.wall_time_s,
            escape(&f.outcome),
            escape(&f.replay)
        );
    }
    o.push_str("</table>\n</body></html>\n");
    o
}

fn summary_section(o: &mut String, s: &Summary) {
    let _ = writeln!(
        o,
        "<p class=\"big\"><b>Success: {} / {} = {:.1}%</b> (Wilson 95%: {:.1}% – {:.1}%)</p>",
        s.successes,
        s.n,
        100.0 * s.success_rate,
        100.0 * s.wilson_low,
        100.0 * s.wilson_high
    );
    o.push_str("<h2>Summary</h2>\n<table><tr><th>failed trials by stage</th><th>trials</th></tr>\n");
    let by_stage: Vec<Vec<String>> = s.failures_by_stage.iter().map(|(k, v)| vec![k.clone(), v.to_string()]).collect();
    rows(o, &by_stage);
    o.push_str("</table>\n<table><tr><th>figure (median / p95 / max)</th><th>value</th></tr>\n");
    let mut figures = vec![
        vec!["detection error at the grasp point".to_string(), mm(&s.detection_error_m)],
        vec!["tcp error at the grasp point".into(), mm(&s.tcp_error_grasp_m)],
        vec!["tcp error at the throw point".into(), mm(&s.tcp_error_throw_m)],
        vec!["object's shift in the hand, grasp point to carry".into(), mm(&s.lift_shift_m)],
        vec!["object's slip in the hand, lift to throw point".into(), mm(&s.carry_slip_m)],
    ];
    if let (Some(a), Some(b)) = (s.planning_ms.median, s.planning_ms.p95) {
        figures.push(vec!["planning time (median / p95)".into(), format!("{a:.1} / {b:.1} ms")]);
    }
    if !s.motions_by_planner.is_empty() {
        figures.push(vec!["motions planned by the workspace / joint tree".into(), planner_counts(s)]);
    }
    if !s.grasps_by_kind.is_empty() {
        figures.push(vec!["grasps taken".into(), super::grasp_stats::grasp_counts(s)]);
    }
    if !s.rejections_of_failed.is_empty() {
        figures.push(vec![
            "candidates of the failed objects, rejected by".into(),
            super::grasp_stats::rejection_counts(s),
        ]);
    }
    if let (Some(a), Some(b)) = (s.wall_time_s.median, s.wall_time_s.p95) {
        figures.push(vec!["wall time per trial (median / p95)".into(), format!("{a:.1} / {b:.1} s")]);
    }
    figures.push(vec!["unexpected contacts".into(), s.unexpected_contacts.to_string()]);
    figures.push(vec!["trials per minute".into(), format!("{:.2}", s.trials_per_minute)]);
    rows(o, &figures);
    o.push_str("</table>\n");
}

/// An object's type: its name without the trial's index suffix (`cookie_box_1` → `cookie_box`).
pub fn object_type(name: &str) -> &str {
    match name.rsplit_once('_') {
        Some((stem, n)) if !stem.is_empty() && !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()) => stem,
        _ => name,
    }
}

/// The objects of one type over a batch.
#[derive(Default)]
struct TypeStats<'a> {
    shape: &'a str,
    objects: usize,
    in_bin: usize,
    failures: BTreeMap<&'static str, usize>,
}

fn objects_section(o: &mut String, records: &[TrialRecord]) {
    let mut by: BTreeMap<&str, TypeStats> = BTreeMap::new();
    for ob in records.iter().flat_map(|r| &r.objects) {
        let e = by.entry(object_type(&ob.name)).or_insert(TypeStats { shape: &ob.kind, ..TypeStats::default() });
        e.objects += 1;
        e.in_bin += usize::from(ob.in_bin);
        if let Some(f) = ob.failure_stage.filter(|_| !ob.in_bin) {
            *e.failures.entry(f.as_str()).or_insert(0) += 1;
        }
    }
    o.push_str("<h2>Success by object</h2>\n<table><tr><th>object</th><th>shape</th><th>objects</th><th>in the bin</th><th>rate</th><th>failures by stage</th></tr>\n");
    let table: Vec<Vec<String>> = by
        .iter()
        .map(|(name, t)| {
            let f: Vec<String> = t.failures.iter().map(|(k, v)| format!("{k} {v}")).collect();
            let (n, ok) = (t.objects, t.in_bin);
            vec![name.to_string(), t.shape.to_string(), n.to_string(), ok.to_string(), pct(ok, n), f.join(", ")]
        })
        .collect();
    rows(o, &table);
    o.push_str("</table>\n");
}

/// A cell of the table-region grid.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Region {
    /// x range, m.
    pub x: (f64, f64),
    /// y range, m.
    pub y: (f64, f64),
    /// Objects put there.
    pub objects: usize,
    /// Of them, in the bin at the end.
    pub in_bin: usize,
}

/// Cells of a grid over the objects' table positions (`cells` = columns in x, rows in y).
/// Rows run from high y to low y, as on the top-view map.
pub fn by_region(records: &[TrialRecord], cells: (usize, usize)) -> Vec<Vec<Region>> {
    let pts: Vec<(f64, f64, bool)> = records
        .iter()
        .flat_map(|r| r.objects.iter().map(|o| (o.x, o.y, o.in_bin)))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    if pts.is_empty() {
        return vec![];
    }
    let span = |f: fn(&(f64, f64, bool)) -> f64| {
        let lo = pts.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        ((lo * 100.0).floor() / 100.0, ((hi * 100.0).ceil() / 100.0).max((lo * 100.0).floor() / 100.0 + 0.01))
    };
    let ((x0, x1), (y0, y1)) = (span(|p| p.0), span(|p| p.1));
    let (nx, ny) = (cells.0.max(1), cells.1.max(1));
    let (wx, wy) = ((x1 - x0) / nx as f64, (y1 - y0) / ny as f64);
    let mut grid = vec![vec![Region::default(); nx]; ny];
    for (row, line) in grid.iter_mut().enumerate() {
        let j = ny - 1 - row;
        for (i, cell) in line.iter_mut().enumerate() {
            cell.x = (x0 + wx * i as f64, x0 + wx * (i + 1) as f64);
            cell.y = (y0 + wy * j as f64, y0 + wy * (j + 1) as f64);
        }
    }
    for (x, y, ok) in pts {
        let i = (((x - x0) / wx) as usize).min(nx - 1);
        let j = (((y - y0) / wy) as usize).min(ny - 1);
        let cell = &mut grid[ny - 1 - j][i];
        cell.objects += 1;
        cell.in_bin += usize::from(ok);
    }
    grid
}

fn region_section(o: &mut String, records: &[TrialRecord]) {
    let grid = by_region(records, (3, 3));
    if grid.is_empty() {
        return;
    }
    o.push_str("<h2>Success by table region</h2>\n<p class=\"note\">Where the objects were put (base frame, m; the arm is toward +x, the bin toward +y), seen from above as on the map: objects in the bin / objects.</p>\n<table class=\"region\">\n");
    for line in &grid {
        o.push_str("<tr>");
        for Region { x: (xa, xb), y: (ya, yb), objects: n, in_bin: ok } in line {
            let rate = if *n > 0 { *ok as f64 / *n as f64 } else { f64::NAN };
            // red (0) to green (1), grey where nothing was put
            let bg = if rate.is_finite() { format!("hsl({:.0},70%,80%)", 120.0 * rate) } else { "#eee".into() };
            let _ = write!(
                o,
                "<td style=\"background:{bg}\"><b>{ok} / {n}</b> ({})<br><small>x {xa:.2} … {xb:.2}<br>y {ya:.2} … {yb:.2}</small></td>",
                pct(*ok, *n)
            );
        }
        o.push_str("</tr>\n");
    }
    o.push_str("</table>\n");
}

fn failures_section(o: &mut String, page: &Page) {
    let failed: Vec<&TrialRecord> = page.records.iter().filter(|r| !r.success).collect();
    let _ = writeln!(o, "<h2>Failed trials ({})</h2>", failed.len());
    if failed.is_empty() {
        o.push_str("<p>None.</p>\n");
        return;
    }
    if page.gallery.is_empty() {
        let _ = writeln!(
            o,
            "<p class=\"note\">Frames of the failures are rendered on replay: <code>{}</code></p>",
            escape(&page.gallery_command)
        );
    }
    let replay = |r: &TrialRecord| page.summary.failed.iter().find(|f| f.trial == r.trial).map(|f| f.replay.clone());
    for r in failed {
        let stage = r.failure_stage.map_or("failed", |f| f.as_str());
        let _ =
            writeln!(o, "<div class=\"trial\" id=\"trial-{}\"><h3>Trial {} ({})</h3>", r.trial, r.trial, escape(stage));
        let cmd = replay(r).unwrap_or_else(|| format!("kinect-grasp trials --replay {}", r.seed));
        let _ = writeln!(o, "<p>replay: <code>{}</code></p>", escape(&cmd));
        if let Some(e) = &r.error {
            let _ = writeln!(o, "<p>error: {}</p>", escape(e));
        }
        o.push_str("<table><tr><th>object</th><th>x, y (m), yaw</th><th>outcome</th><th>why</th><th>cause</th></tr>\n");
        let objs: Vec<Vec<String>> = r
            .objects
            .iter()
            .map(|ob| {
                let outcome = if ob.in_bin { "in the bin" } else { ob.failure_stage.map_or("failed", |f| f.as_str()) };
                vec![
                    ob.name.clone(),
                    format!("{:.3}, {:.3}, {:.0}°", ob.x, ob.y, ob.yaw_deg),
                    outcome.to_string(),
                    ob.reason.clone().unwrap_or_default(),
                    ob.cause.as_ref().map_or(String::new(), |c| format!("{}: {}", c.kind.as_str(), c.what)),
                ]
            })
            .collect();
        rows(o, &objs);
        o.push_str("</table>\n");
        if !r.contacts.is_empty() {
            let c: Vec<String> = r
                .contacts
                .iter()
                .map(|c| {
                    let moved =
                        if c.moved_m > 0.0 { format!(", moved it {:.1} mm", c.moved_m * 1e3) } else { String::new() };
                    format!(
                        "{} × {} ({}) at {:.1} s ({} episodes{moved})",
                        c.robot,
                        c.other,
                        c.touched.as_str(),
                        c.t,
                        c.episodes
                    )
                })
                .collect();
            let _ = writeln!(o, "<p>unexpected contacts: {}</p>", escape(&c.join("; ")));
        }
        if let Some(g) = page.gallery.get(&r.trial) {
            let _ = writeln!(o, "<p class=\"note\">{}</p>", escape(&g.note));
            if let Some(p) = &g.sheet {
                o.push_str(&figure(p));
            }
            if let Some(c) = &g.clip {
                let _ = writeln!(o, "<p><a href=\"{}\">clip of these seconds (GIF)</a></p>", escape(c));
            }
        }
        o.push_str("</div>\n");
    }
}

/// Writes the page to `path`.
pub fn write(path: &Path, page: &Page) -> Result<(), ReportError> {
    std::fs::write(path, render(page))
        .map_err(|e| ReportError::Write { path: path.display().to_string(), message: e.to_string() })
}

/// The pictures at `paths` with their captions, read for inlining.
pub fn pictures(paths: &[(String, std::path::PathBuf)]) -> Result<Vec<Picture>, ReportError> {
    paths
        .iter()
        .map(|(caption, p)| {
            let bytes = std::fs::read(p)
                .map_err(|e| ReportError::Write { path: p.display().to_string(), message: e.to_string() })?;
            Ok(Picture { caption: caption.clone(), bytes })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::FailureStage;
    use crate::trials::ObjectRecord;

    #[test]
    fn base64_matches_rfc_4648() {
        // RFC 4648 §10's test vectors
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }

    #[test]
    fn names_lose_their_index_and_text_is_escaped() {
        assert_eq!(object_type("cookie_box_12"), "cookie_box");
        assert_eq!(object_type("tea_tin"), "tea_tin");
        assert_eq!(object_type("x_"), "x_");
        assert_eq!(escape("a<b & 'c'"), "a&lt;b &amp; &#39;c&#39;");
    }

    fn object(name: &str, x: f64, y: f64, ok: bool) -> ObjectRecord {
        ObjectRecord {
            name: name.into(),
            kind: "box".into(),
            x,
            y,
            yaw_deg: 45.0,
            in_bin: ok,
            failure_stage: (!ok).then_some(FailureStage::Grasp),
            reason: (!ok).then(|| "closed on air".to_string()),
            detection_error_m: None,
            tcp_error_grasp_m: None,
            tcp_error_throw_m: None,
            carry_slip_m: None,
            lift_shift_m: None,
            planning_ms: vec![],
            planners: vec![],
            grasps: vec![],
            rejected: vec![],
            cause: None,
        }
    }

    #[test]
    fn regions_count_objects_where_they_were_put() {
        let mut a = TrialRecord::blank(0, 1, false);
        a.objects = vec![object("box_0", -0.78, -0.30, false), object("box_1", -0.60, 0.15, true)];
        let mut b = TrialRecord::blank(1, 2, true);
        b.objects = vec![object("box_0", -0.61, 0.14, true)];
        let g = by_region(&[a, b], (3, 3));
        assert_eq!((g.len(), g[0].len()), (3, 3));
        // high y, high x: the top-right cell holds both successes; low y, low x the failure
        assert_eq!((g[0][2].objects, g[0][2].in_bin), (2, 2));
        assert_eq!((g[2][0].objects, g[2][0].in_bin), (1, 0));
        assert_eq!(g.iter().flatten().map(|c| c.objects).sum::<usize>(), 3);
        assert!((g[2][0].x.0 + 0.78).abs() < 1e-9 && (g[0][2].y.1 - 0.15).abs() < 1e-9);
    }

    #[test]
    fn the_page_lists_failures_with_their_replay_and_inlines_pictures() {
        let mut fail = TrialRecord::blank(3, 99, false);
        fail.failure_stage = Some(FailureStage::Grasp);
        fail.objects = vec![object("cookie_box_0", -0.7, 0.0, false)];
        let records = vec![TrialRecord::blank(0, 1, true), fail];
        let summary = super::super::report::summarise(&records, " --spec s.toml");
        let png = vec![0x89, b'P', b'N', b'G'];
        let mut gallery = BTreeMap::new();
        gallery.insert(
            3,
            GalleryEntry {
                trial: 3,
                sheet: Some(Picture { caption: "frames".into(), bytes: png.clone() }),
                clip: Some("gallery/trial-3.gif".into()),
                note: "cookie_box_0 failed at 41.0 s".into(),
            },
        );
        let page = Page {
            header: None,
            summary: &summary,
            records: &records,
            plots: vec![Picture { caption: "a plot".into(), bytes: png }],
            gallery,
            gallery_command: "kinect-grasp report r.jsonl --gallery 5".into(),
        };
        let html = render(&page);
        assert!(html.contains("<b>Success: 1 / 2 = 50.0%</b>"), "{html}");
        assert!(html.contains("<code>kinect-grasp trials --replay 99 --spec s.toml</code>"));
        assert!(html.contains("closed on air"));
        assert_eq!(html.matches("<img src=\"data:image/png;base64,iVBORw==\"").count(), 2);
        assert!(html.contains("href=\"gallery/trial-3.gif\""));
        assert!(!html.contains("<script"));
    }
}
