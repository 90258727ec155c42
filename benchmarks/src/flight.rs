//! A rendered flight for the vision and renderer benchmarks: `benchmarks/scene.toml`'s
//! motion, both cameras at the size asked for, rendered once; then served pair after pair,
//! forwards and backwards (the motion reversed, the body rates negated), retimed at the
//! camera's period, so that a benchmark can take any number of pairs and the trackers see
//! continuous motion throughout.

use std::path::PathBuf;

use anyhow::Context;
use bench::sequence::{SceneConfig, Sequence};
use protocol::SimTime;
use protocol::link::CameraFrame;

/// The scene file.
pub fn scene_path() -> PathBuf {
    crate::workspace_dir().join("benchmarks/scene.toml")
}

/// The scene with both cameras `width` × `height`.
pub fn scene(width: u16, height: u16) -> anyhow::Result<SceneConfig> {
    let path = scene_path();
    let mut scene =
        SceneConfig::load(&path).with_context(|| format!("reading {}", path.display()))?;
    for image in [&mut scene.cameras.front, &mut scene.cameras.down] {
        image.width = width;
        image.height = height;
    }
    scene
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(scene)
}

/// One capture: both frames and the body rates then.
#[derive(Debug, Clone)]
pub struct Pair {
    /// `cam_d`'s frame.
    pub down: CameraFrame,
    /// `cam_f`'s frame.
    pub front: CameraFrame,
    /// The true body rates at the capture, rad/s (what telemetry would carry).
    pub rates_rad_s: [f64; 3],
}

/// The rendered captures and their period.
#[derive(Debug, Clone)]
pub struct Flight {
    captures: Vec<Pair>,
    period_us: u64,
}

impl Flight {
    /// Renders the scene at `width` × `height`.
    pub fn render(width: u16, height: u16) -> anyhow::Result<Self> {
        let scene = scene(width, height)?;
        let mut sequence = Sequence::new(&scene, 1)?;
        let mut captures = Vec::new();
        while let Some(step) = sequence.next_step()? {
            if let Some(capture) = step.capture {
                captures.push(Pair {
                    down: capture.down,
                    front: capture.front,
                    rates_rad_s: capture.truth.body_rates_rad_s,
                });
            }
        }
        anyhow::ensure!(
            captures.len() >= 2,
            "the scene gives fewer than two captures"
        );
        Ok(Self {
            captures,
            period_us: (1e6 / scene.cameras.rate_hz).round() as u64,
        })
    }

    /// Captures rendered.
    pub fn len(&self) -> usize {
        self.captures.len()
    }

    /// Never: a flight has at least two captures.
    pub fn is_empty(&self) -> bool {
        self.captures.is_empty()
    }

    /// The rendered capture the `k`-th served one is, and whether it is played backwards.
    fn source(&self, k: u64) -> (usize, bool) {
        let n = self.captures.len() as u64;
        let m = k % (2 * n - 2);
        if m < n {
            (m as usize, false)
        } else {
            ((2 * n - 2 - m) as usize, true)
        }
    }

    /// The `k`-th capture served, stamped `k` periods from zero.
    pub fn pair(&self, k: u64) -> Pair {
        let (index, backwards) = self.source(k);
        let mut pair = self.captures[index].clone();
        let t = SimTime::from_micros(k * self.period_us);
        pair.down.capture = t;
        pair.front.capture = t;
        pair.down.seq = k as u32;
        pair.front.seq = k as u32;
        if backwards {
            pair.rates_rad_s = pair.rates_rad_s.map(|r| -r);
        }
        pair
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_replay_goes_forwards_then_backwards_and_time_only_forwards() {
        let flight = Flight::render(80, 60).unwrap();
        let n = flight.len() as u64;
        assert_eq!(n, 121, "4 s at 30 Hz, both ends");
        let sources: Vec<(usize, bool)> = (0..2 * n).map(|k| flight.source(k)).collect();
        assert_eq!(sources[0], (0, false));
        assert_eq!(sources[n as usize - 1], (n as usize - 1, false));
        assert_eq!(sources[n as usize], (n as usize - 2, true));
        assert_eq!(sources[2 * n as usize - 2], (0, false));
        // Consecutive served captures are consecutive rendered ones: no jump.
        for w in sources.windows(2) {
            assert_eq!(w[0].0.abs_diff(w[1].0), 1, "{w:?}");
        }
        let (a, b) = (flight.pair(5), flight.pair(n + 5));
        assert!(b.down.capture > a.down.capture);
        assert_eq!(
            b.down.capture.as_micros() - a.down.capture.as_micros(),
            n * 33_333
        );
        assert_eq!(a.down.pixels.len(), 80 * 60);
    }
}
