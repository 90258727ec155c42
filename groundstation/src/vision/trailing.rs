//! A dominant surface being passed: on the trailing side of a slide or a climb (not in the
//! paper; issue 24).
//!
//! Why. S1–S4 (eq. 23–26) and eq. 42 read the flow of the mesh's dominant surface
//! ([`super::ttc`]) as that of what lies ahead of the displacement. A slide begun at a
//! pillar's edge, the pillar 0.34 m wide 0.87 m ahead (evaluation world `corridors-1132`;
//! `-1077` and `-1176` alike): a quarter of a metre into the slide the pillar, leaving the
//! view on the trailing side, held more of the mesh than the far background and took the
//! fit. Its flow, fifteen times the background's, read as a rise (eq. 42 stopped the
//! slide), and its leaving as the fall of S2: blocked, where the pillar had been passed,
//! and the vehicle climbed to the ceiling and declared a dead end.
//!
//! How. The view moves towards the trailing side ([`super::passage::Motion`]); a surface
//! lying there is being passed and cannot be what the displacement runs into. While a slide
//! or a climb moves the view at `min_speed_m_s` or more, a frame whose dominant surface
//! has three quarters of its points or more past the middle of the view on the trailing
//! side gives nothing to that axis's WMA and alarm (they keep what they had, as for an
//! unsure fit), and no deviation to eq. 42. A surface spread across the view holds about
//! half its points either side of the middle, one being passed all of them on the trailing
//! side; three quarters lies between, with room for a few stray points. An obstacle's edge
//! passed is seen as before: once the background takes the middle of the view its flow
//! steps down against the WMA of the obstacle's (S1, S3); the obstacle's last frames past
//! the middle, skipped, only hold the reference where it was.

use super::FlowSample;
use super::passage::Motion;

/// The share of the surface's points past the middle that makes it trailing.
const TRAILING_SHARE: f64 = 0.75;

/// Whether the surface of the points `inliers` of `samples` (positions from the principal
/// point) lies on the trailing side of `motion` at `speed_m_s`; `false` below
/// `min_speed_m_s` (the way the view moves is not told) or without points.
pub fn trailing(
    samples: &[FlowSample],
    inliers: &[bool],
    motion: Motion,
    speed_m_s: f64,
    min_speed_m_s: f64,
) -> bool {
    if !(speed_m_s.is_finite() && speed_m_s.abs() >= min_speed_m_s) {
        return false;
    }
    let (axis, sign) = motion.flow_direction(speed_m_s);
    let (past, all) = samples.iter().zip(inliers).filter(|(_, kept)| **kept).fold(
        (0usize, 0usize),
        |(past, all), (s, _)| {
            (
                past + usize::from(s.position_px[axis] * sign > 0.0),
                all + 1,
            )
        },
    );
    all > 0 && past as f64 >= TRAILING_SHARE * all as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::grid;

    /// A mesh of 12 × 9 points 17.5 px apart, centred on the principal point.
    fn mesh() -> Vec<FlowSample> {
        grid(12, 9, 192.0 / 11.0, [0.0, 0.0])
            .into_iter()
            .map(|p| FlowSample::new(p, [0.0, 0.0]))
            .collect()
    }

    fn kept(samples: &[FlowSample], keep: impl Fn(f64, f64) -> bool) -> Vec<bool> {
        samples
            .iter()
            .map(|s| keep(s.position_px.x, s.position_px.y))
            .collect()
    }

    #[test]
    fn a_surface_past_the_middle_the_way_the_view_moves_is_trailing() {
        let samples = mesh();
        // A pillar at the right of the view, 44 px and beyond.
        let pillar = kept(&samples, |x, _| x > 44.0);
        // Sliding left (body −Y), the view moves right: the pillar is being passed.
        assert!(trailing(&samples, &pillar, Motion::Lateral, -0.15, 0.05));
        // Sliding right, it lies ahead of the slide.
        assert!(!trailing(&samples, &pillar, Motion::Lateral, 0.15, 0.05));
        // Too slow to tell.
        assert!(!trailing(&samples, &pillar, Motion::Lateral, -0.02, 0.05));
        // Climbing, the view moves down: a box top below the middle is being passed.
        let below = kept(&samples, |_, y| y > 5.0);
        assert!(trailing(&samples, &below, Motion::Climb, 0.3, 0.05));
        assert!(!trailing(&samples, &below, Motion::Climb, -0.3, 0.05));
    }

    #[test]
    fn a_surface_across_the_view_or_none_is_not_trailing() {
        let samples = mesh();
        let all = vec![true; samples.len()];
        assert!(!trailing(&samples, &all, Motion::Lateral, -0.15, 0.05));
        // Two thirds past the middle: not yet.
        let most = kept(&samples, |x, _| x > -45.0);
        assert!(!trailing(&samples, &most, Motion::Lateral, -0.15, 0.05));
        let none = vec![false; samples.len()];
        assert!(!trailing(&samples, &none, Motion::Lateral, -0.15, 0.05));
        assert!(!trailing(&samples, &all, Motion::Lateral, f64::NAN, 0.05));
    }
}
