//! The simulated Kinect v1 depth sensor: a clean rendered depth frame in, the sensor's frame out.
//! It owns the noise model ([`crate::camera::KinectNoise`] at the sensor's 320×240 intrinsics,
//! or none), its per-pixel terms kept from frame to frame, and its own seeded generator (ChaCha8,
//! one draw per noisy frame), so every reader of the simulated camera gets the same sensor.

use super::DepthWindow;
use crate::camera::{
    CleanSupport, DepthImage, KinectNoise, KinectNoiseParams, NoiseBuffers, NoiseKind, kinect_depth_intrinsics,
    span_bounds,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A seeded Kinect (or exact) depth sensor over the renderer.
#[derive(Debug, Clone)]
pub struct KinectSensor {
    /// `None`: the renderer's exact depth.
    noise: Option<KinectNoise>,
    buffers: NoiseBuffers,
    rng: ChaCha8Rng,
}

impl KinectSensor {
    /// The sensor with `kind` noise, its generator seeded with `seed`.
    pub fn new(kind: NoiseKind, seed: u64) -> Self {
        let noise = match kind {
            NoiseKind::Kinect => Some(KinectNoise::new(KinectNoiseParams::default(), kinect_depth_intrinsics())),
            NoiseKind::None => None,
        };
        Self { noise, buffers: NoiseBuffers::default(), rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// The sensor's reading of a clean rendered frame.
    pub fn read(&mut self, clean: &DepthImage) -> DepthImage {
        match &self.noise {
            Some(n) => n.apply_with(clean, &mut self.rng, &mut self.buffers),
            None => clean.clone(),
        }
    }

    /// The part of the clean frame that [`Self::read_within`] reads for `spans` of a
    /// `w`×`h` frame: with the noise, its [`KinectNoise::clean_support`]; without, the spans'
    /// bounding box. `None` when the spans hold no pixel.
    pub fn window_for(&self, spans: &[(usize, usize)], w: usize, h: usize) -> Option<DepthWindow> {
        match &self.noise {
            Some(n) => n.clean_support(spans, w, h),
            None => {
                let (u0, u1, v0, v1) = span_bounds(spans, w, h)?;
                Some(CleanSupport { u0, u1, v0, v1, shadow_px_m: 0.0 })
            }
        }
    }

    /// [`Self::read`] for a reader that looks only at the columns `spans[v].0..spans[v].1` of
    /// each row `v`: those pixels are as [`Self::read`] gives them (with the noise, only they are
    /// computed and the others are 0; without, the frame is the clean one, whole).
    pub fn read_within(&mut self, clean: &DepthImage, spans: &[(usize, usize)]) -> DepthImage {
        match &self.noise {
            Some(n) => n.apply_within(clean, &mut self.rng, &mut self.buffers, spans),
            None => clean.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> DepthImage {
        let k = kinect_depth_intrinsics();
        let mut d = DepthImage::new(k.width, k.height);
        for (i, z) in d.data.iter_mut().enumerate() {
            let (u, v) = (i % k.width, i / k.width);
            *z = if (100..140).contains(&u) && (80..120).contains(&v) { 1.1 } else { 1.5 + 0.001 * v as f32 };
        }
        d
    }

    #[test]
    fn the_sensor_is_the_noise_model_with_a_chacha8_stream_of_its_seed() {
        let clean = scene();
        let n = KinectNoise::new(KinectNoiseParams::default(), kinect_depth_intrinsics());
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut sensor = KinectSensor::new(NoiseKind::Kinect, 7);
        for _ in 0..3 {
            assert_eq!(sensor.read(&clean), n.apply(&clean, &mut rng));
        }
        let spans: Vec<(usize, usize)> = (0..clean.height).map(|v| (v / 2, v / 2 + 90)).collect();
        let within = sensor.read_within(&clean, &spans);
        let whole = n.apply(&clean, &mut rng);
        for (i, (a, b)) in within.data.iter().zip(&whole.data).enumerate() {
            let (u, v) = (i % clean.width, i / clean.width);
            let inside = (spans[v].0..spans[v].1).contains(&u);
            assert_eq!(a.to_bits(), if inside { b.to_bits() } else { 0 }, "pixel ({u}, {v})");
        }
    }

    #[test]
    fn without_noise_the_sensor_reads_the_clean_frame() {
        let clean = scene();
        let mut sensor = KinectSensor::new(NoiseKind::None, 1);
        assert_eq!(sensor.read(&clean), clean);
        assert_eq!(sensor.read_within(&clean, &[(0, 3)]), clean);
    }

    /// A pixel `(u, v)` at a depth edge whose right side is nearer than 1 m and at least 0.1 m
    /// nearer than its left (a surface whose projector shadow falls to its left), with 40
    /// columns to spare on its left; `None` when the frame has none.
    fn near_edge(d: &DepthImage) -> Option<(usize, usize)> {
        (8..d.height - 8).step_by(7).find_map(|v| {
            let row = &d.data[v * d.width..(v + 1) * d.width];
            (100..d.width - 1)
                .find(|&u| row[u + 1] > 0.0 && row[u + 1] < 1.0 && row[u] > row[u + 1] + 0.1)
                .map(|u| (u, v))
        })
    }

    #[test]
    fn the_reading_of_the_clean_window_equals_that_of_the_whole_frame_bit_for_bit() {
        use crate::sim::Sim;
        use rand::Rng;
        let mut sim = Sim::load(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/table_clearing.xml")).expect("scene");
        let k = kinect_depth_intrinsics();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // a read region like the detector's over the table (a run of frames, for the sensor's
        // cache of surface terms), then random rectangles (their edges across depth edges of
        // every kind, the projector's shadow falling in from beyond the right one)
        let table: Vec<(usize, usize)> =
            (0..k.height).map(|v| if v < 176 { (41 + v / 5, 257 - v / 6) } else { (0, 0) }).collect();
        let mut valid = [0usize; 2];
        for (n, kind) in [NoiseKind::Kinect, NoiseKind::None].into_iter().enumerate() {
            for r in 0..40 {
                crate::sim::render::tests::random_state(&mut sim, &mut rng);
                let spans = if r == 0 {
                    table.clone()
                } else if let Some((u, v)) =
                    (r % 2 == 0).then(|| near_edge(&sim.render_depth().expect("depth"))).flatten()
                {
                    // right of the spans by more than the surface terms' margin, a near surface
                    // whose projector shadow falls into them
                    (0..k.height)
                        .map(|w| if w + 8 >= v && w < v + 8 { (u.saturating_sub(80), u - 19) } else { (0, 0) })
                        .collect()
                } else {
                    let (u0, v0) = (rng.random_range(0..k.width - 20), rng.random_range(0..k.height - 20));
                    let (u1, v1) = (rng.random_range(u0 + 1..=k.width), rng.random_range(v0 + 1..=k.height));
                    (0..k.height).map(|v| if (v0..v1).contains(&v) { (u0, u1) } else { (0, 0) }).collect()
                };
                let (mut whole, mut part) = (KinectSensor::new(kind, 3), KinectSensor::new(kind, 3));
                let window = part.window_for(&spans, k.width, k.height).expect("window");
                for f in 0..if r == 0 { 12 } else { 3 } {
                    // the state, then the arm moving a little
                    if f > 0 {
                        let mut q = sim.arm_q();
                        q[1] += rng.random_range(-0.02..0.02);
                        sim.reset_arm(&q);
                        sim.forward();
                    }
                    let a = whole.read_within(&sim.render_depth().expect("depth"), &spans);
                    let b = part.read_within(&sim.render_depth_within(window).expect("window"), &spans);
                    for (i, (x, y)) in a.data.iter().zip(&b.data).enumerate() {
                        let (u, v) = (i % k.width, i / k.width);
                        if (spans[v].0..spans[v].1).contains(&u) {
                            assert_eq!(
                                x.to_bits(),
                                y.to_bits(),
                                "{kind:?}, {r}, frame {f}: pixel ({u}, {v}) {x} against {y}"
                            );
                            valid[n] += (*x > 0.0) as usize;
                        }
                    }
                }
            }
        }
        assert!(valid.iter().all(|&n| n > 200_000), "valid pixels compared: {valid:?}");
    }
}
