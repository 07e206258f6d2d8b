//! The stateful detector, one frame at a time: eq. 4 foreground and components, eq. 5 against
//! the references `stable_window_s·k/n` old (s), then the top fit of each stable component and
//! its target in the base frame (m, rad). Timestamps must not decrease.

use super::PerceptionError;
use super::background::{Background, TablePlane};
use super::detections::{Component, ComponentStatus, DebugImages, Detections, Score, Target};
use super::geometry::PixelGeometry;
use super::mask::Mask;
use super::params::DetectorParams;
use super::segment::{Blob, Segmenter, labels_of};
use super::stability::{self, History};
use super::top_surface::{self, TopFit};
use super::tracking::{FitCache, Tracks};
use crate::camera::{CameraCalibration, DepthImage};

/// The stateful detector: background, table plane, precomputed per-pixel rays and thresholds,
/// and the frame history for eq. 5.
#[derive(Debug, Clone)]
pub struct Detector {
    params: DetectorParams,
    calib: CameraCalibration,
    background: Background,
    table: TablePlane,
    geom: PixelGeometry,
    history: History,
    seg: Segmenter,
    tracks: Tracks,
    last_time: Option<f64>,
    fits: FitCache,
}

impl Detector {
    /// A detector for frames of the calibrated camera, with the background of the empty table.
    pub fn new(
        params: DetectorParams,
        calibration: CameraCalibration,
        background: Background,
    ) -> Result<Self, PerceptionError> {
        params.validate()?;
        let k = calibration.intrinsics;
        if background.width != k.width || background.height != k.height {
            return Err(PerceptionError::WrongSize {
                what: "background",
                width: background.width,
                height: background.height,
                len: background.depth.len(),
                expect_w: k.width,
                expect_h: k.height,
            });
        }
        let table = TablePlane::estimate(&background, &calibration, &params)?;
        let geom = PixelGeometry::new(&calibration, &table, &background, &params);
        Ok(Self {
            params,
            calib: calibration,
            background,
            table,
            geom,
            history: History::default(),
            seg: Segmenter::new(k.width, k.height),
            tracks: Tracks::default(),
            last_time: None,
            fits: FitCache::default(),
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// The pixels [`Detector::process`] reads: per row `v`, the columns `lo..hi` of
    /// `read_region()[v]` (the search region grown by one pixel). Every other pixel of a frame
    /// is read as invalid, so a frame that holds depth only there (a camera model that computes
    /// only those pixels) gives the same detections as the whole frame.
    pub fn read_region(&self) -> &[(usize, usize)] {
        &self.geom.read_spans
    }

    /// The table plane estimated from the background.
    pub fn table(&self) -> &TablePlane {
        &self.table
    }

    /// The calibration in use.
    pub fn calibration(&self) -> &CameraCalibration {
        &self.calib
    }

    /// The background model.
    pub fn background(&self) -> &Background {
        &self.background
    }

    /// Forgets the frame history and the tracks (a new scene; the background is kept).
    pub fn reset(&mut self) {
        self.history = History::default();
        self.tracks.clear();
        self.last_time = None;
        self.fits.clear();
    }

    /// Processes one frame taken at `time_s` (s, non-decreasing). `ignore` marks pixels to
    /// disregard (e.g. the projection of the arm and hand); they are never foreground and never
    /// count for or against a fit. Frames of the wrong size are an error; NaN, negative or zero
    /// depths are invalid pixels.
    pub fn process(
        &mut self,
        frame: &DepthImage,
        time_s: f64,
        ignore: Option<&Mask>,
    ) -> Result<Detections, PerceptionError> {
        self.process_inner(frame, time_s, ignore, None)
    }

    /// [`Detector::process`] that also returns the intermediate images.
    pub fn process_debug(
        &mut self,
        frame: &DepthImage,
        time_s: f64,
        ignore: Option<&Mask>,
    ) -> Result<(Detections, DebugImages), PerceptionError> {
        let mut dbg = DebugImages::default();
        let d = self.process_inner(frame, time_s, ignore, Some(&mut dbg))?;
        Ok((d, dbg))
    }

    fn check_size(&self, what: &'static str, w: usize, h: usize, len: usize) -> Result<(), PerceptionError> {
        let k = &self.calib.intrinsics;
        if w != k.width || h != k.height || len != w * h {
            return Err(PerceptionError::WrongSize {
                what,
                width: w,
                height: h,
                len,
                expect_w: k.width,
                expect_h: k.height,
            });
        }
        Ok(())
    }

    /// Checks a frame's size, its ignore mask's and its time, and takes the time as the last.
    fn accept(&mut self, frame: &DepthImage, time_s: f64, ignore: Option<&Mask>) -> Result<(), PerceptionError> {
        self.check_size("frame", frame.width, frame.height, frame.data.len())?;
        if let Some(m) = ignore {
            self.check_size("ignore mask", m.width, m.height, m.data.len())?;
        }
        if !time_s.is_finite() {
            return Err(PerceptionError::TimeWentBack { time_s, previous_s: self.last_time.unwrap_or(0.0) });
        }
        if let Some(prev) = self.last_time
            && time_s < prev
        {
            return Err(PerceptionError::TimeWentBack { time_s, previous_s: prev });
        }
        self.last_time = Some(time_s);
        Ok(())
    }

    /// [`Detector::process`], drawing the intermediate images into `dbg` when given.
    fn process_inner(
        &mut self,
        frame: &DepthImage,
        time_s: f64,
        ignore: Option<&Mask>,
        dbg: Option<&mut DebugImages>,
    ) -> Result<Detections, PerceptionError> {
        self.accept(frame, time_s, ignore)?;
        let p = self.params;
        let blobs = self.seg.segment(frame, ignore, &self.geom, &p);
        let references = self.history.references(time_s, &p);
        let fractions = references.fractions(frame, &blobs, &p);
        let moving = stability::moving_groups(&blobs, &fractions, &p);
        let input = FrameIn { frame, ignore, time_s };
        let mut work = FrameWork {
            out: Detections { time_s, reference_time_s: references.window.map(|r| r.0), ..Default::default() },
            top: dbg.as_ref().map(|_| vec![false; frame.data.len()]),
        };
        for (c, stable) in blobs.iter().zip(fractions) {
            let comp = self.judge(&input, c, stable, moving.contains(&c.group), &mut work);
            work.out.components.push(comp);
        }
        self.tracks.end_frame();
        self.fits.end_frame();
        self.history.push(time_s, frame, p.history_spacing_s, p.stable_window_s);
        if let Some(d) = dbg {
            d.foreground = self.seg.foreground_vec();
            d.labels = labels_of(&blobs, frame.data.len());
            d.top = work.top.unwrap_or_default();
        }
        Ok(work.out)
    }

    /// What becomes of component `c` whose unchanged fraction (eq. 5) is `stable`, in a mask blob
    /// with a moving part when `group_moving`; a target is added to `work`.
    fn judge(
        &mut self,
        input: &FrameIn<'_>,
        c: &Blob,
        stable: Option<f64>,
        group_moving: bool,
        work: &mut FrameWork,
    ) -> Component {
        let p = self.params;
        let mut comp = Component {
            bbox: c.bbox,
            area_px: c.pixels.len(),
            stable_fraction: 0.0,
            status: ComponentStatus::Target,
            confidence: 0.0,
            fit_rms_m: 0.0,
            occluded: c.touches_ignored || c.touches_border,
            footprint: None,
            track_id: None,
        };
        if c.pixels.len() >= p.min_area_px {
            comp.footprint = super::Footprint::of(c, input.frame, &self.geom, &self.table);
        }
        if c.pixels.len() < p.min_area_px || c.pixels.len() > p.max_area_px {
            comp.status = ComponentStatus::Area;
            return comp;
        }
        let Some(stable) = stable else {
            comp.status = ComponentStatus::NoReference;
            return comp;
        };
        comp.stable_fraction = stable;
        if comp.stable_fraction < p.stable_fraction || group_moving {
            comp.status = ComponentStatus::Moving;
            return comp;
        }
        match self.fit(input, c, work) {
            Err(status) => comp.status = status,
            Ok(fit) if !self.geom.on_table([fit.outline.centre().x, fit.outline.centre().y]) => {
                comp.status = ComponentStatus::OffTable;
            }
            Ok(fit) => {
                let score = Score::of(&fit, c, comp.stable_fraction, &p);
                comp.confidence = score.confidence;
                comp.fit_rms_m = fit.rms_m;
                comp.occluded = score.occluded;
                if !(score.confidence >= p.min_confidence) {
                    comp.status = ComponentStatus::LowConfidence;
                } else {
                    let tracks = &mut self.tracks;
                    let t =
                        Target::from_fit(&fit, c, &self.table, score, |centre| tracks.assign(centre, p.track_match_m));
                    comp.track_id = Some(t.track_id);
                    work.out.targets.push(t);
                }
            }
        }
        comp
    }

    /// The top fit of stable component `c`: the last frame's when it still holds (not while
    /// debug images are drawn), else a new one (counted in `work`); a success is kept for the
    /// next frame.
    fn fit(&mut self, input: &FrameIn<'_>, c: &Blob, work: &mut FrameWork) -> Result<TopFit, ComponentStatus> {
        let p = &self.params;
        let cached =
            if p.reuse_fits && work.top.is_none() { self.fits.find(c, input.time_s, p.refit_after_s) } else { None };
        let (result, fitted_at) = match cached {
            Some((fit, t)) => (Ok(fit), t),
            None => {
                work.out.fits += 1;
                let fit = top_surface::fit_component(input.frame, input.ignore, c, &self.geom, p, work.top.as_mut());
                (fit, input.time_s)
            }
        };
        if let Ok(fit) = &result {
            self.fits.keep(c, fit, fitted_at);
        }
        result
    }
}

/// One frame and what goes with it.
struct FrameIn<'a> {
    frame: &'a DepthImage,
    ignore: Option<&'a Mask>,
    time_s: f64,
}

/// What a frame builds up while its components are judged.
struct FrameWork {
    out: Detections,
    /// The top-surface debug image, when one is drawn.
    top: Option<Vec<bool>>,
}
