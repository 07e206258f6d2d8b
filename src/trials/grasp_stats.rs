//! The grasps a batch took and why the candidates of its failed objects were rejected, counted
//! for the summary: the rejection lines of a trial record (`side end az 4 tilt 0: <reason>`)
//! sorted into classes of reason.

use super::report::Summary;
use std::collections::BTreeMap;

/// The class of a candidate's rejection line (`side end az 4 tilt 0: <reason>`): `ik` (no
/// solution within the joint limits), `collision with the table` / `an object` / `an
/// unrecognised region` / `<name>` (every IK solution collides), `approach` (the hand cannot
/// back off along the approach), `closing` (the fingers would meet something), `lift`, `path`
/// (the planner's budget), `not ranked` (beyond the best eight), or the reason's first word.
pub fn rejection_class(line: &str) -> String {
    let why = line.split_once(": ").map_or(line, |(_, w)| w);
    let why = why.strip_prefix("blocked by a neighbour: ").unwrap_or(why);
    let named = |what: &str| {
        let what = what.trim();
        if what.starts_with("table") {
            "the table".to_string()
        } else if what.starts_with("object_") {
            "an object".to_string()
        } else if what.starts_with("unrecognised_") {
            "an unrecognised region".to_string()
        } else {
            what.split_whitespace().next().unwrap_or(what).to_string()
        }
    };
    if why.starts_with("ik") {
        "ik".into()
    } else if why.contains("cannot back off") {
        "approach".into()
    } else if let Some((_, pair)) = why.split_once("collides, e.g. ") {
        let other = pair.split_once(" x ").map_or(pair, |(_, b)| b);
        format!("collision with {}", named(other.split(" (").next().unwrap_or(other)))
    } else if why.contains("closing fingers meet") || why.contains("pre-shaped fingers meet") {
        "closing".into()
    } else if why.contains("straight lift") {
        "lift".into()
    } else if why.starts_with("budget") {
        "path".into()
    } else if why.contains("best-ranked") {
        "not ranked".into()
    } else {
        why.split([':', ' ']).next().unwrap_or(why).to_string()
    }
}

/// The grasps taken by kind, most first: `side end 120, side long 7 (candidates tried per grasp:
/// median 1, max 14)`.
pub fn grasp_counts(s: &Summary) -> String {
    let list = most_first(&s.grasps_by_kind);
    match (s.candidates_tried.median, s.candidates_tried.max) {
        (Some(m), Some(x)) => format!("{list} (candidates tried per grasp: median {m:.0}, max {x:.0})"),
        _ => list,
    }
}

/// The failed objects' candidate rejections by class, most first.
pub fn rejection_counts(s: &Summary) -> String {
    most_first(&s.rejections_of_failed)
}

/// `key count, key count, ...`, the largest count first (ties by key).
fn most_first(counts: &BTreeMap<String, usize>) -> String {
    let mut v: Vec<(&String, &usize)> = counts.iter().collect();
    v.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    v.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trials::report::tests::{object, trial};
    use crate::trials::report::{summarise, to_markdown};

    #[test]
    fn rejections_are_classed_and_grasps_counted_by_kind() {
        assert_eq!(
            rejection_class("side end az 4 tilt 0: ik: no IK solution of the goal pose within the joint limits"),
            "ik"
        );
        assert_eq!(
            rejection_class(
                "side long az 94 tilt 0: collision: every IK solution collides, e.g. arm_4_link x table_top (0.0000 m apart)"
            ),
            "collision with the table"
        );
        assert_eq!(
            rejection_class(
                "side round az 0 tilt 0, hand pre-shaped to 0.80 rad: blocked by a neighbour: collision: every IK solution collides, e.g. bh_f3_proximal x object_2 (0.0000 m apart)"
            ),
            "collision with an object"
        );
        assert_eq!(
            rejection_class(
                "side end az 4 tilt 0: collision: the hand cannot back off 0.015 m from the grasp along -v"
            ),
            "approach"
        );
        assert_eq!(
            rejection_class("side end az 0 tilt 20: the closing fingers meet bh_f1_distal x object_3"),
            "closing"
        );
        assert_eq!(rejection_class("top top az 3 tilt 90: no straight lift"), "lift");
        assert_eq!(rejection_class("side long az 90 tilt 35: not among the best-ranked"), "not ranked");
        let g = |kind, face, tilt_deg| crate::task::GraspChoice {
            kind,
            face,
            azimuth_deg: 0.0,
            tilt_deg,
            candidates_tried: 3,
        };
        use crate::task::{GraspFace, GraspKind};
        let mut a = object(&["workspace", "workspace"]);
        a.grasps = vec![g(GraspKind::Side, GraspFace::End, 0.0), g(GraspKind::Side, GraspFace::Long, 20.0)];
        let mut b = object(&[]);
        b.in_bin = false;
        b.rejected = vec!["side end az 4 tilt 0: ik: no IK solution".into(), "top top az 3 tilt 90: ik: none".into()];
        let s = summarise(&[trial(0, vec![a, b])], "");
        assert_eq!(s.grasps_by_kind.get("side end"), Some(&1));
        assert_eq!(s.grasps_by_kind.get("side long, tilted"), Some(&1));
        assert_eq!(s.rejections_of_failed.get("ik"), Some(&2));
        assert!(to_markdown(&s).contains(
            "| grasps taken | side end 1, side long, tilted 1 (candidates tried per grasp: median 3, max 3) |"
        ));
        assert!(to_markdown(&s).contains("rejected by | ik 2 |"));
    }
}
