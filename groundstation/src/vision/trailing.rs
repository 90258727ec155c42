//! A dominant surface being passed: on the trailing side of a slide (not in the paper;
//! issue 24).
//!
//! Why. S1, S2 (eq. 23–24) and eq. 42 read the flow of the mesh's dominant surface
//! ([`super::ttc`]) as that of what lies ahead of the slide. A slide begun at a pillar's
//! edge, the pillar 0.34 m wide 0.87 m ahead (evaluation world `corridors-1132`; `-1077`
//! alike): a quarter of a metre into the slide the pillar, leaving the view on the trailing
//! side, held more of the mesh than the far background and took the fit. Its flow, fifteen
//! times the background's, read as a rise (eq. 42 stopped the slide), and its leaving as
//! the fall of S2: blocked, where the pillar had been passed, and the vehicle climbed to
//! the ceiling and declared a dead end.
//!
//! How. The view moves towards the trailing side ([`super::passage::Motion`]); a surface
//! lying there is being passed and cannot be what the slide runs into. While a slide moves
//! the view at `min_speed_m_s` or more, a frame whose dominant surface has three quarters
//! of its points or more past the middle of the view on the trailing side gives nothing to
//! the lateral WMA and alarm (they keep what they had, as for an unsure fit), and no
//! deviation to eq. 42. A surface spread across the view holds about half its points
//! either side of the middle, one being passed all of them on the trailing side; three
//! quarters lies between, with room for a few stray points. An obstacle's edge passed is
//! seen as before: once the background takes the middle of the view its flow steps down
//! against the WMA of the obstacle's (S1); the obstacle's last frames past the middle,
//! skipped, only hold the reference where it was.
//!
//! Not the climb. Climbing, the surface below the middle is the obstacle's own face, its
//! top passing, and S3 is that face's flow giving way to what lies above it. Applied to the
//! climb as well, the rule held the face's reference while a side wall 0.4 m away, with a
//! flow like the face's, took the middle of the view: S3 never fell, and the climb beside
//! a low wall 1.54 m tall went on to its bound (`corridors-1072`, a dead end declared
//! where it had passed).

use super::FlowSample;
use super::passage::Motion;

/// The share of the surface's points past the middle that makes it trailing.
const TRAILING_SHARE: f64 = 0.75;

/// Whether the surface of the points `inliers` of `samples` (positions from the principal
/// point) lies on the trailing side of a slide at `speed_m_s` (body +Y positive); `false`
/// below `min_speed_m_s` (the way the view moves is not told) or without points.
pub fn trailing(
    samples: &[FlowSample],
    inliers: &[bool],
    speed_m_s: f64,
    min_speed_m_s: f64,
) -> bool {
    if !(speed_m_s.is_finite() && speed_m_s.abs() >= min_speed_m_s) {
        return false;
    }
    let (axis, sign) = Motion::Lateral.flow_direction(speed_m_s);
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
        assert!(trailing(&samples, &pillar, -0.15, 0.05));
        // Sliding right, it lies ahead of the slide.
        assert!(!trailing(&samples, &pillar, 0.15, 0.05));
        // Too slow to tell.
        assert!(!trailing(&samples, &pillar, -0.02, 0.05));
        // Only the image's x counts: a surface below the middle is not beside the slide.
        let below = kept(&samples, |_, y| y > 5.0);
        assert!(!trailing(&samples, &below, -0.15, 0.05));
    }

    #[test]
    fn a_surface_across_the_view_or_none_is_not_trailing() {
        let samples = mesh();
        let all = vec![true; samples.len()];
        assert!(!trailing(&samples, &all, -0.15, 0.05));
        // Two thirds past the middle: not yet.
        let most = kept(&samples, |x, _| x > -45.0);
        assert!(!trailing(&samples, &most, -0.15, 0.05));
        let none = vec![false; samples.len()];
        assert!(!trailing(&samples, &none, -0.15, 0.05));
        assert!(!trailing(&samples, &all, f64::NAN, 0.05));
    }
}
