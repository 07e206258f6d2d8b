//! Background subtraction (paper eq. 4) and segmentation. A pixel k is foreground when
//! `B_k − N_k ≥ δ(B_k)` with `δ(z) = delta_m + delta_per_m2·z²` (m; signed: only what stands in
//! front of the background can be an object, a pixel farther away is a hole), or, where the
//! background has no depth, when its point stands `min_top_height_m` above the table. Both reduce
//! to one precomputed per-pixel limit: foreground ⟺ `0 < N_k < limit_k`. Then a 3×3 opening on
//! a bit-packed mask and 8-connected components, where two neighbours whose depths jump by more
//! than `split_depth_jump_m` are not connected (objects whose silhouettes touch in the image are
//! separate components: the nearer one's outline is a jump in depth).
//!
//! Pixel geometry: the base-frame point of pixel k at planar depth z is `C + z·r_k` (C = camera
//! centre, r_k = R·((u−cx)/fx, (v−cy)/fy, 1)); its height above the table is `h_C + z·s_k` with
//! `s_k = n·r_k`.

use super::background::{Background, TablePlane};
use super::{DetectorParams, PixelBox};
use crate::camera::{CameraCalibration, DepthImage, grow_spans};
use crate::math::Vec3;

/// A per-pixel mask (row-major, `true` = set), e.g. the pixels to ignore.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// `width * height` flags, row-major.
    pub data: Vec<bool>,
}

impl Mask {
    /// An empty (all-false) mask.
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![false; width * height] }
    }

    /// Flag at (u, v); false out of bounds.
    #[inline]
    pub fn get(&self, u: usize, v: usize) -> bool {
        u < self.width && v < self.height && self.data[v * self.width + u]
    }

    /// Sets (u, v); ignored out of bounds.
    #[inline]
    pub fn set(&mut self, u: usize, v: usize, on: bool) {
        if u < self.width && v < self.height {
            self.data[v * self.width + u] = on;
        }
    }
}

/// Per-pixel geometry and thresholds precomputed from the calibration, table and background.
#[derive(Debug, Clone)]
pub struct PixelGeometry {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Camera centre, base frame.
    pub camera: Vec3,
    /// Camera height above the table, m.
    pub h_cam: f64,
    /// Camera centre in table-plane coordinates.
    pub cam_2d: [f64; 2],
    /// Per pixel: n·r_k (height gained per metre of planar depth; negative, looking down).
    pub s: Vec<f64>,
    /// Per pixel: e1·r_k and e2·r_k (in-plane motion per metre of planar depth).
    pub a: Vec<[f64; 2]>,
    /// Foreground iff `0 < N_k < limit_k` (0 outside the search region).
    pub limit: Vec<f32>,
    /// Pixel sees the table (its background lies on the table plane; largest part, holes filled).
    pub table_mask: Vec<bool>,
    /// Pixel's ray passes over the table below `max_top_height_m` (the search region).
    pub roi: Vec<bool>,
    /// Per row, the range of 64-pixel words holding search-region pixels.
    pub row_words: Vec<(usize, usize)>,
    /// Per row, the columns `lo..hi` of the frame the detector reads: the search region grown
    /// by one pixel (eq. 5 compares a pixel with its 3×3 neighbourhood), as one span per row.
    /// Every other pixel is read as invalid, whatever the frame holds there.
    pub read_spans: Vec<(usize, usize)>,
    calib: CameraCalibration,
    table: TablePlane,
}

impl PixelGeometry {
    /// Precomputes rays, heights and eq. 4 limits.
    pub fn new(calib: &CameraCalibration, table: &TablePlane, bg: &Background, p: &DetectorParams) -> Self {
        let k = &calib.intrinsics;
        let (w, h) = (k.width, k.height);
        let rot = calib.base_from_camera.rotation;
        let camera = calib.base_from_camera.translation.vector;
        let h_cam = table.height(&camera);
        let c2 = table.to_2d(&camera);
        let mut s = Vec::with_capacity(w * h);
        let mut a = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let r = rot * k.backproject(u as f64, v as f64, 1.0);
                s.push(table.normal.dot(&r));
                a.push([table.e1.dot(&r), table.e2.dot(&r)]);
            }
        }
        let band = table.band(p);
        let table_mask: Vec<bool> = (0..w * h)
            .map(|i| {
                let z = bg.depth[i] as f64;
                z > 0.0 && (h_cam + z * s[i]).abs() <= band
            })
            .collect();
        // the table seen by the camera: the table mask's largest 8-connected part, holes filled
        let main = largest_component(&table_mask, w, h);
        let filled = fill_holes(&main, w, h);
        let mut geom = Self {
            width: w,
            height: h,
            camera,
            h_cam,
            cam_2d: [c2.x, c2.y],
            s,
            a,
            limit: Vec::new(),
            table_mask: filled,
            roi: Vec::new(),
            row_words: Vec::new(),
            read_spans: Vec::new(),
            calib: *calib,
            table: *table,
        };
        // search region: pixels whose ray passes over the table at some height in
        // [0, max_top_height_m] (sampled every 2 cm), i.e. that can see an object on it
        let steps = ((p.max_top_height_m / 0.02).ceil() as usize).max(1);
        // the samples of a ray are points of one segment of the plane, so the pixels that see
        // them lie on the image segment between the first's and the last's: where no table pixel
        // is within a pixel of that segment's box, none of them can be on the table
        let table_px = SummedArea::new(&geom.table_mask, w, h);
        let roi: Vec<bool> = (0..w * h)
            .map(|i| {
                let end = |hh: f64| geom.on_plane(i, hh).and_then(|q| geom.table_pixel(q));
                if let (Some(a), Some(b)) = (end(0.0), end(p.max_top_height_m)) {
                    let (u0, u1) = (a.0.min(b.0).floor() - 1.0, a.0.max(b.0).ceil() + 1.0);
                    let (v0, v1) = (a.1.min(b.1).floor() - 1.0, a.1.max(b.1).ceil() + 1.0);
                    if !table_px.any(u0, u1, v0, v1) {
                        return false;
                    }
                }
                (0..=steps).any(|j| {
                    let hh = p.max_top_height_m * j as f64 / steps as f64;
                    geom.on_plane(i, hh).is_some_and(|q| geom.on_table(q))
                })
            })
            .collect();
        let s = &geom.s;
        let limit = (0..w * h)
            .map(|i| {
                if !roi[i] {
                    return 0.0;
                }
                let b = bg.depth[i] as f64;
                if b > 0.0 {
                    (b - (p.delta_m + p.delta_per_m2 * b * b)).max(0.0) as f32
                } else if s[i] < -1e-9 {
                    // h_C + z·s ≥ h_min  ⟺  z ≤ (h_min − h_C)/s
                    ((p.min_top_height_m - h_cam) / s[i]).max(0.0) as f32
                } else {
                    0.0
                }
            })
            .collect();
        // per row, the search region's columns from its first to its last
        let extent: Vec<(usize, usize)> = (0..h)
            .map(|v| {
                let r = &roi[v * w..(v + 1) * w];
                match (r.iter().position(|x| *x), r.iter().rposition(|x| *x)) {
                    (Some(a), Some(b)) => (a, b + 1),
                    _ => (0, 0),
                }
            })
            .collect();
        geom.row_words = extent.iter().map(|&(a, b)| if a < b { (a / 64, (b - 1) / 64 + 1) } else { (0, 0) }).collect();
        geom.read_spans = grow_spans(&extent, h, w, 1);
        geom.limit = limit;
        geom.roi = roi;
        geom
    }

    /// True when pixel `k` lies in [`Self::read_spans`].
    #[inline]
    pub fn readable(&self, k: usize) -> bool {
        let (u, v) = (k % self.width.max(1), k / self.width.max(1));
        self.read_spans.get(v).is_some_and(|&(lo, hi)| u >= lo && u < hi)
    }

    /// True when the table-plane point at in-plane coordinates `q` is on the table (the pixel
    /// that sees it in the empty background shows the table).
    pub fn on_table(&self, q: [f64; 2]) -> bool {
        let Some((u, v)) = self.table_pixel(q) else { return false };
        let (u, v) = (u.round(), v.round());
        u >= 0.0
            && v >= 0.0
            && (u as usize) < self.width
            && (v as usize) < self.height
            && self.table_mask[v as usize * self.width + u as usize]
    }

    /// Where the camera sees the table-plane point at in-plane coordinates `q` (pixels, not
    /// rounded); `None` behind the camera.
    fn table_pixel(&self, q: [f64; 2]) -> Option<(f64, f64)> {
        let pb = self.table.from_2d(&nalgebra::Vector2::new(q[0], q[1]), 0.0);
        self.calib.intrinsics.project(&self.calib.to_camera(&pb))
    }

    /// Height above the table of pixel k at planar depth z, m.
    #[inline]
    pub fn height(&self, k: usize, z: f64) -> f64 {
        self.h_cam + z * self.s[k]
    }

    /// In-plane coordinates where pixel k's ray crosses the plane `h` above the table; `None`
    /// when the ray does not descend to it.
    #[inline]
    pub fn on_plane(&self, k: usize, h: f64) -> Option<[f64; 2]> {
        let s = self.s[k];
        if !(s < -1e-9) {
            return None;
        }
        let t = (h - self.h_cam) / s;
        if !(t > 0.0) {
            return None;
        }
        Some([self.cam_2d[0] + t * self.a[k][0], self.cam_2d[1] + t * self.a[k][1]])
    }

    /// In-plane coordinates of pixel k's measured point at planar depth z.
    #[inline]
    pub fn point_2d(&self, k: usize, z: f64) -> [f64; 2] {
        [self.cam_2d[0] + z * self.a[k][0], self.cam_2d[1] + z * self.a[k][1]]
    }
}

/// Counts of set pixels of a `w`×`h` mask over boxes, in constant time a box.
struct SummedArea {
    w: usize,
    h: usize,
    /// `(w + 1)·(h + 1)`: entry `(v, u)` counts the pixels above and left of `(u, v)`.
    sum: Vec<u32>,
}

impl SummedArea {
    fn new(m: &[bool], w: usize, h: usize) -> Self {
        let mut sum = vec![0u32; (w + 1) * (h + 1)];
        for v in 0..h {
            let mut row = 0u32;
            for u in 0..w {
                row += u32::from(m.get(v * w + u).copied().unwrap_or(false));
                sum[(v + 1) * (w + 1) + u + 1] = sum[v * (w + 1) + u + 1] + row;
            }
        }
        Self { w, h, sum }
    }

    /// True when a pixel of the box `u0..=u1` × `v0..=v1` (pixel coordinates, clipped to the
    /// image; a NaN bound is the image's edge) is set.
    fn any(&self, u0: f64, u1: f64, v0: f64, v1: f64) -> bool {
        let clip = |a: f64, b: f64, n: usize| -> Option<(usize, usize)> {
            let (a, b) = (a.max(0.0), b.min(n as f64 - 1.0));
            (a <= b).then(|| (a as usize, b as usize + 1))
        };
        let (Some((a, b)), Some((c, d))) = (clip(u0, u1, self.w), clip(v0, v1, self.h)) else { return false };
        let at = |v: usize, u: usize| self.sum[v * (self.w + 1) + u];
        at(d, b) + at(c, a) > at(c, b) + at(d, a)
    }
}

fn largest_component(m: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut seen = vec![false; w * h];
    let mut best: Vec<usize> = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !m[start] || seen[start] {
            continue;
        }
        let mut comp = Vec::new();
        seen[start] = true;
        stack.push(start);
        while let Some(i) = stack.pop() {
            comp.push(i);
            for j in neighbours8(i, w, h) {
                if m[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if comp.len() > best.len() {
            best = comp;
        }
    }
    let mut out = vec![false; w * h];
    for i in best {
        out[i] = true;
    }
    out
}

/// Sets every pixel not reachable from the image border through unset pixels (4-connected).
pub(crate) fn fill_holes(m: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut outside = vec![false; w * h];
    let mut stack: Vec<usize> = Vec::with_capacity(w + h);
    let seed = |i: usize, outside: &mut [bool], stack: &mut Vec<usize>| {
        if !m[i] && !outside[i] {
            outside[i] = true;
            stack.push(i);
        }
    };
    for u in 0..w {
        seed(u, &mut outside, &mut stack);
        seed((h - 1) * w + u, &mut outside, &mut stack);
    }
    for v in 0..h {
        seed(v * w, &mut outside, &mut stack);
        seed(v * w + w - 1, &mut outside, &mut stack);
    }
    while let Some(i) = stack.pop() {
        let (u, v) = (i % w, i / w);
        if u > 0 {
            seed(i - 1, &mut outside, &mut stack);
        }
        if u + 1 < w {
            seed(i + 1, &mut outside, &mut stack);
        }
        if v > 0 {
            seed(i - w, &mut outside, &mut stack);
        }
        if v + 1 < h {
            seed(i + w, &mut outside, &mut stack);
        }
    }
    outside.iter().map(|o| !o).collect()
}

#[inline]
pub(crate) fn neighbours4(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (u, v) = (i % w, i / w);
    [(u > 0).then(|| i - 1), (u + 1 < w).then(|| i + 1), (v > 0).then(|| i - w), (v + 1 < h).then(|| i + w)]
        .into_iter()
        .flatten()
}

#[inline]
fn neighbours8(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (u, v) = (i % w, i / w);
    let (u, v) = (u as i64, v as i64);
    [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)].into_iter().filter_map(move |(du, dv)| {
        let (x, y) = (u + du, v + dv);
        (x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h).then(|| y as usize * w + x as usize)
    })
}

/// One 8-connected foreground component.
#[derive(Debug, Clone, PartialEq)]
pub struct Blob {
    /// Pixel indices (row-major).
    pub pixels: Vec<u32>,
    /// Bounding box.
    pub bbox: PixelBox,
    /// Touches the image border, or is cut (at a depth jump) from a blob of the foreground
    /// mask that does.
    pub touches_border: bool,
    /// Touches an ignored pixel (4-neighbour), or is cut from a blob of the mask that does.
    pub touches_ignored: bool,
    /// The blob of the foreground mask (8-connected, no depth cut) this component is part of:
    /// components with the same group touch in the image.
    pub group: usize,
}

/// Reusable buffers of the bit-packed segmentation.
#[derive(Debug, Clone)]
pub struct Segmenter {
    w: usize,
    h: usize,
    words: usize,
    fg: Vec<u64>,
    tmp: Vec<u64>,
    ign: Vec<u64>,
}

impl Segmenter {
    /// Buffers for `w × h` frames.
    pub fn new(w: usize, h: usize) -> Self {
        let words = w.div_ceil(64);
        Self { w, h, words, fg: vec![0; words * h], tmp: vec![0; words * h], ign: vec![0; words * h] }
    }

    /// Foreground (eq. 4), opening, components.
    pub fn segment(
        &mut self,
        frame: &DepthImage,
        ignore: Option<&super::Mask>,
        geom: &PixelGeometry,
        p: &DetectorParams,
    ) -> Vec<Blob> {
        let (w, h, words) = (self.w, self.h, self.words);
        // eq. 4 as one branch-free comparison per pixel, only over the search region's words
        self.fg.iter_mut().for_each(|x| *x = 0);
        for v in 0..h {
            let (j0, j1) = geom.row_words[v];
            let row = &frame.data[v * w..(v + 1) * w];
            let lim = &geom.limit[v * w..(v + 1) * w];
            for j in j0..j1 {
                let lo = j * 64;
                let hi = (lo + 64).min(w);
                let bits = if hi - lo == 64 {
                    let (n, l): (&[f32; 64], &[f32; 64]) = match (row[lo..hi].try_into(), lim[lo..hi].try_into()) {
                        (Ok(n), Ok(l)) => (n, l),
                        _ => continue,
                    };
                    let mut m = [0u8; 64];
                    for b in 0..64 {
                        m[b] = ((n[b] > 0.0) & (n[b] < l[b])) as u8;
                    }
                    pack_bytes(&m)
                } else {
                    let mut bits = 0u64;
                    for (b, (n, l)) in row[lo..hi].iter().zip(&lim[lo..hi]).enumerate() {
                        bits |= (((*n > 0.0) & (*n < *l)) as u64) << b;
                    }
                    bits
                };
                self.fg[v * words + j] = bits;
            }
        }
        self.ign.iter_mut().for_each(|x| *x = 0);
        if let Some(m) = ignore {
            // only the words the components' neighbours can fall in: the read spans'
            for v in 0..h {
                let (lo, hi) = geom.read_spans.get(v).copied().unwrap_or((0, 0));
                if lo >= hi {
                    continue;
                }
                for j in lo / 64..hi.div_ceil(64).min(words) {
                    let lo = j * 64;
                    let hi = (lo + 64).min(w);
                    let on = &m.data[v * w + lo..v * w + hi];
                    let bits = match <&[bool; 64]>::try_from(on) {
                        Ok(full) => pack_bytes(&full.map(u8::from)),
                        Err(_) => on.iter().enumerate().fold(0u64, |acc, (b, x)| acc | (u64::from(*x) << b)),
                    };
                    self.ign[v * words + j] = bits;
                    self.fg[v * words + j] &= !bits;
                }
            }
        }
        for _ in 0..p.open_radius_px {
            morph(&self.fg, &mut self.tmp, words, h, w, false);
            std::mem::swap(&mut self.fg, &mut self.tmp);
        }
        for _ in 0..p.open_radius_px {
            morph(&self.fg, &mut self.tmp, words, h, w, true);
            std::mem::swap(&mut self.fg, &mut self.tmp);
        }
        let jump = p.split_depth_jump_m as f32;
        self.components(&frame.data, if jump > 0.0 { jump } else { f32::INFINITY })
    }

    /// 8-connected components of `fg` from its row runs (union–find on runs; a run touches the
    /// runs of the row above that overlap it widened by one pixel), where neighbouring pixels
    /// whose depths (`depth`, row-major) differ by more than `jump` m are not connected: a run
    /// is cut where the depth jumps, and two runs of adjacent rows join only through a pixel
    /// pair that does not jump.
    fn components(&mut self, depth: &[f32], jump: f32) -> Vec<Blob> {
        let (w, h, words) = (self.w, self.h, self.words);
        let mut runs: Vec<(usize, usize, usize)> = Vec::new(); // (v, u0, u1 inclusive)
        let mut row_start = vec![0usize; h + 1];
        for v in 0..h {
            row_start[v] = runs.len();
            let row = &self.fg[v * words..(v + 1) * words];
            let mut u = 0;
            while u < w {
                let (j, b) = (u / 64, u % 64);
                let word = row[j] & (u64::MAX << b);
                if word == 0 {
                    u = (j + 1) * 64;
                    continue;
                }
                let start = j * 64 + word.trailing_zeros() as usize;
                let mut e = start;
                loop {
                    let (j2, b2) = (e / 64, e % 64);
                    if j2 >= words {
                        e = w;
                        break;
                    }
                    let unset = !row[j2] & (u64::MAX << b2);
                    if unset == 0 {
                        e = (j2 + 1) * 64;
                        continue;
                    }
                    e = j2 * 64 + unset.trailing_zeros() as usize;
                    break;
                }
                let e = e.min(w);
                let z = &depth[v * w..(v + 1) * w];
                let mut a = start;
                for x in start + 1..e {
                    if (z[x] - z[x - 1]).abs() > jump {
                        runs.push((v, a, x - 1));
                        a = x;
                    }
                }
                runs.push((v, a, e - 1));
                u = e;
            }
        }
        row_start[h] = runs.len();
        // `parent`: the components (no pixel pair across a depth jump); `whole`: the mask's own
        // 8-connected blobs, depth jumps or not. A component cut out of a blob that touches the
        // border or ignored pixels is flagged as that blob is (the hand of a person whose arm
        // reaches in from outside the view, cut from the arm where the depth jumps, is still
        // part of something not wholly seen)
        let mut parent: Vec<usize> = (0..runs.len()).collect();
        let mut whole = parent.clone();
        fn find(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        fn union(p: &mut [usize], a: usize, b: usize) {
            let (ra, rb) = (find(p, a), find(p, b));
            if ra != rb {
                p[ra.max(rb)] = ra.min(rb);
            }
        }
        // runs of one row cut at a jump
        for v in 0..h {
            for r in row_start[v] + 1..row_start[v + 1] {
                if runs[r - 1].2 + 1 == runs[r].1 {
                    union(&mut whole, r - 1, r);
                }
            }
        }
        for v in 1..h {
            let (prev, cur) = (row_start[v - 1]..row_start[v], row_start[v]..row_start[v + 1]);
            let (z, za) = (&depth[v * w..(v + 1) * w], &depth[(v - 1) * w..v * w]);
            let mut k = prev.start;
            for r in cur {
                let (_, a0, a1) = runs[r];
                // skip runs of the row above that end before this one's widened start
                while k < prev.end && runs[k].2 + 1 < a0 {
                    k += 1;
                }
                let mut q = k;
                while q < prev.end && runs[q].1 <= a1 + 1 {
                    let (_, b0, b1) = runs[q];
                    union(&mut whole, r, q);
                    // some pixel of this run and an 8-neighbour of it in the run above that
                    // do not jump in depth
                    let joined = (a0.max(b0.saturating_sub(1))..=a1.min(b1 + 1))
                        .any(|x| (x.saturating_sub(1).max(b0)..=(x + 1).min(b1)).any(|y| (z[x] - za[y]).abs() <= jump));
                    if joined {
                        union(&mut parent, r, q);
                    }
                    q += 1;
                }
            }
        }
        let mut whole_flags = vec![(false, false); runs.len()];
        let ign_row = |y: usize, a: usize, b: usize| any_bits(&self.ign[y * words..(y + 1) * words], a, b);
        let run_flags = |r: usize| {
            let (v, u0, u1) = runs[r];
            let border = v == 0 || v + 1 == h || u0 == 0 || u1 + 1 == w;
            let ignored = (v > 0 && ign_row(v - 1, u0, u1))
                || (v + 1 < h && ign_row(v + 1, u0, u1))
                || (u0 > 0 && ign_row(v, u0 - 1, u0 - 1))
                || (u1 + 1 < w && ign_row(v, u1 + 1, u1 + 1));
            (border, ignored)
        };
        for r in 0..runs.len() {
            let root = find(&mut whole, r);
            let (b, i) = run_flags(r);
            whole_flags[root].0 |= b;
            whole_flags[root].1 |= i;
        }
        let mut index_of_root = vec![usize::MAX; runs.len()];
        let mut out: Vec<Blob> = Vec::new();
        for r in 0..runs.len() {
            let root = find(&mut parent, r);
            let (v, u0, u1) = runs[r];
            if index_of_root[root] == usize::MAX {
                index_of_root[root] = out.len();
                out.push(Blob {
                    pixels: Vec::new(),
                    bbox: PixelBox { u_min: u0, v_min: v, u_max: u1, v_max: v },
                    touches_border: false,
                    touches_ignored: false,
                    group: find(&mut whole, r),
                });
            }
            let (border, ignored) = whole_flags[find(&mut whole, r)];
            let blob = &mut out[index_of_root[root]];
            blob.pixels.extend((u0..=u1).map(|u| (v * w + u) as u32));
            blob.bbox.u_min = blob.bbox.u_min.min(u0);
            blob.bbox.u_max = blob.bbox.u_max.max(u1);
            blob.bbox.v_max = v;
            blob.touches_border |= border;
            blob.touches_ignored |= ignored;
        }
        out
    }

    /// The last foreground mask as flags.
    pub fn foreground_vec(&self) -> Vec<bool> {
        let mut out = vec![false; self.w * self.h];
        for v in 0..self.h {
            for u in 0..self.w {
                out[v * self.w + u] = self.fg[v * self.words + u / 64] >> (u % 64) & 1 == 1;
            }
        }
        out
    }
}

/// Packs 64 bytes of 0/1 into a word (byte i → bit i): per 8 bytes, the multiply gathers the
/// low bit of byte i into bit 56 + i (the partial products never overlap, so nothing carries).
#[inline]
fn pack_bytes(m: &[u8; 64]) -> u64 {
    let mut bits = 0u64;
    for (j, c) in m.chunks_exact(8).enumerate() {
        let mut b8 = [0u8; 8];
        b8.copy_from_slice(c);
        let x = u64::from_le_bytes(b8);
        bits |= (x.wrapping_mul(0x0102_0408_1020_4080) >> 56) << (8 * j);
    }
    bits
}

/// True when any bit in pixel columns `a..=b` of a bit-packed row is set.
fn any_bits(row: &[u64], a: usize, b: usize) -> bool {
    (a / 64..=b / 64).any(|j| {
        let lo = if j == a / 64 { u64::MAX << (a % 64) } else { u64::MAX };
        let hi = if j == b / 64 { u64::MAX >> (63 - b % 64) } else { u64::MAX };
        row.get(j).is_some_and(|x| x & lo & hi != 0)
    })
}

/// Component labels (0 = none, i = `blobs[i-1]`).
pub fn labels_of(blobs: &[Blob], n: usize) -> Vec<u32> {
    let mut out = vec![0u32; n];
    for (i, b) in blobs.iter().enumerate() {
        for &k in &b.pixels {
            if let Some(x) = out.get_mut(k as usize) {
                *x = i as u32 + 1;
            }
        }
    }
    out
}

/// One 3×3 erosion (`dilate = false`) or dilation of a bit-packed mask; outside = unset.
fn morph(src: &[u64], dst: &mut [u64], words: usize, h: usize, w: usize, dilate: bool) {
    let last_mask = if w.is_multiple_of(64) { u64::MAX } else { (1u64 << (w % 64)) - 1 };
    // horizontal pass into dst
    for v in 0..h {
        for j in 0..words {
            let x = src[v * words + j];
            let prev = if j > 0 { src[v * words + j - 1] } else { 0 };
            let next = if j + 1 < words { src[v * words + j + 1] } else { 0 };
            let left = (x << 1) | (prev >> 63); // bit u holds pixel u−1
            let right = (x >> 1) | (next << 63); // bit u holds pixel u+1
            let mut r = if dilate { x | left | right } else { x & left & right };
            if j + 1 == words {
                r &= last_mask;
            }
            dst[v * words + j] = r;
        }
    }
    // vertical pass, in place with a rolling copy of the previous row
    let mut prev_row: Vec<u64> = vec![0; words];
    for v in 0..h {
        for j in 0..words {
            let cur = dst[v * words + j];
            let up = prev_row[j];
            let down = if v + 1 < h { dst[(v + 1) * words + j] } else { 0 };
            prev_row[j] = cur;
            dst[v * words + j] = if dilate { cur | up | down } else { cur & up & down };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits_from(m: &[bool], w: usize, h: usize) -> Vec<u64> {
        let words = w.div_ceil(64);
        let mut out = vec![0u64; words * h];
        for v in 0..h {
            for u in 0..w {
                if m[v * w + u] {
                    out[v * words + u / 64] |= 1 << (u % 64);
                }
            }
        }
        out
    }

    fn naive(m: &[bool], w: usize, h: usize, dilate: bool) -> Vec<bool> {
        let mut out = vec![false; w * h];
        for v in 0..h {
            for u in 0..w {
                let mut any = false;
                let mut all = true;
                for dv in -1i64..=1 {
                    for du in -1i64..=1 {
                        let (x, y) = (u as i64 + du, v as i64 + dv);
                        let on =
                            x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h && m[y as usize * w + x as usize];
                        any |= on;
                        all &= on;
                    }
                }
                out[v * w + u] = if dilate { any } else { all };
            }
        }
        out
    }

    #[test]
    fn bit_packed_morphology_equals_the_naive_one() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for (w, h) in [(130usize, 7usize), (64, 5), (320, 4)] {
            let m: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.7)).collect();
            let words = w.div_ceil(64);
            let src = bits_from(&m, w, h);
            for dilate in [false, true] {
                let mut dst = vec![0u64; words * h];
                morph(&src, &mut dst, words, h, w, dilate);
                assert_eq!(dst, bits_from(&naive(&m, w, h, dilate), w, h), "w {w} dilate {dilate}");
            }
        }
    }

    #[test]
    fn byte_packing_and_run_components_equal_the_naive_ones() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let m: [u8; 64] = std::array::from_fn(|_| rng.random_range(0..2));
        let want = m.iter().enumerate().fold(0u64, |a, (i, b)| a | (*b as u64) << i);
        assert_eq!(pack_bytes(&m), want);
        // flat depth, connectivity alone; then three depth levels, two of them 3 cm apart (joined)
        // and one 0.5 m behind (cut off by the jump)
        let cases =
            [(130usize, 40usize, 0.45, false), (64, 30, 0.6, false), (200, 20, 0.3, false), (130, 40, 0.7, true)];
        for (w, h, p, levels) in cases {
            let depth: Vec<f32> =
                (0..w * h).map(|_| if levels { [1.0, 1.03, 1.5][rng.random_range(0..3)] } else { 1.2 }).collect();
            let jump = if levels { 0.04 } else { f32::INFINITY };
            let ign: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.05)).collect();
            // as in the pipeline, ignored pixels are never foreground
            let mask: Vec<bool> = (0..w * h).map(|i| rng.random_bool(p) && !ign[i]).collect();
            let mut seg = Segmenter::new(w, h);
            seg.fg = bits_from(&mask, w, h);
            seg.ign = bits_from(&ign, w, h);
            let blobs = seg.components(&depth, jump);
            // naive: 8-connected flood fill
            let mut label = vec![usize::MAX; w * h];
            let mut naive: Vec<Vec<u32>> = Vec::new();
            for s in 0..w * h {
                if !mask[s] || label[s] != usize::MAX {
                    continue;
                }
                let id = naive.len();
                let mut stack = vec![s];
                label[s] = id;
                let mut px = Vec::new();
                while let Some(i) = stack.pop() {
                    px.push(i as u32);
                    for j in neighbours8(i, w, h) {
                        if mask[j] && label[j] == usize::MAX && (depth[j] - depth[i]).abs() <= jump {
                            label[j] = id;
                            stack.push(j);
                        }
                    }
                }
                px.sort_unstable();
                naive.push(px);
            }
            let mut got: Vec<Vec<u32>> = blobs.iter().map(|b| b.pixels.clone()).collect();
            got.sort();
            naive.sort();
            assert_eq!(got, naive, "{w}x{h} levels {levels}");
            // the flags are those of the mask's blob (no depth cut) a component is part of
            let mut whole = vec![usize::MAX; w * h];
            let mut whole_ign: Vec<bool> = Vec::new();
            for s in 0..w * h {
                if !mask[s] || whole[s] != usize::MAX {
                    continue;
                }
                let id = whole_ign.len();
                let (mut stack, mut touches) = (vec![s], false);
                whole[s] = id;
                while let Some(i) = stack.pop() {
                    touches |= neighbours4(i, w, h).any(|j| ign[j]);
                    for j in neighbours8(i, w, h) {
                        if mask[j] && whole[j] == usize::MAX {
                            whole[j] = id;
                            stack.push(j);
                        }
                    }
                }
                whole_ign.push(touches);
            }
            for b in &blobs {
                let touches = whole_ign[whole[b.pixels[0] as usize]];
                assert_eq!(b.touches_ignored, touches);
                let (us, vs): (Vec<usize>, Vec<usize>) =
                    b.pixels.iter().map(|&k| (k as usize % w, k as usize / w)).unzip();
                assert_eq!(b.bbox.u_min, *us.iter().min().expect("px"));
                assert_eq!(b.bbox.v_max, *vs.iter().max().expect("px"));
            }
        }
    }

    #[test]
    fn holes_fill_and_mask_access() {
        let (w, h) = (5, 5);
        let mut m = vec![false; 25];
        for v in 1..4 {
            for u in 1..4 {
                m[v * w + u] = !(u == 2 && v == 2);
            }
        }
        let f = fill_holes(&m, w, h);
        assert!(f[2 * w + 2] && !f[0]);
        let mut mask = Mask::new(3, 2);
        mask.set(2, 1, true);
        mask.set(9, 9, true);
        assert!(mask.get(2, 1) && !mask.get(0, 0) && !mask.get(9, 9));
    }
}
