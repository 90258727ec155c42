//! The vision's baseline: what a bare OpenCV user would write for one camera, one
//! `calcOpticalFlowPyrLK` call between two frames on 100 Shi–Tomasi points, a 21×21 window
//! and 3 pyramid levels (OpenCV's own defaults), the pyramids built inside the call. The
//! corners are found before the clock starts: only the call is timed.

use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;
use protocol::link::CameraFrame;

/// Corners to track.
pub const POINTS: i32 = 100;
/// Window side, px.
pub const WINDOW_PX: i32 = 21;
/// Pyramid levels.
pub const LEVELS: i32 = 3;

/// One frame as OpenCV takes it.
pub fn image(frame: &CameraFrame) -> opencv::Result<Mat> {
    Mat::new_rows_cols_with_data::<u8>(
        i32::from(frame.height),
        i32::from(frame.width),
        &frame.pixels,
    )?
    .try_clone()
}

/// The [`POINTS`] strongest Shi–Tomasi corners of `image`.
pub fn corners(image: &Mat) -> opencv::Result<Vector<Point2f>> {
    let mut points = Vector::<Point2f>::new();
    opencv::imgproc::good_features_to_track(
        image,
        &mut points,
        POINTS,
        0.01,
        8.0,
        &Mat::default(),
        3,
        false,
        0.04,
    )?;
    Ok(points)
}

/// Tracks `points` from `previous` to `next`; returns how many were found.
pub fn track(previous: &Mat, next: &Mat, points: &Vector<Point2f>) -> opencv::Result<usize> {
    let mut moved = Vector::<Point2f>::new();
    let mut status = Vector::<u8>::new();
    let mut error = Vector::<f32>::new();
    opencv::video::calc_optical_flow_pyr_lk(
        previous,
        next,
        points,
        &mut moved,
        &mut status,
        &mut error,
        Size::new(WINDOW_PX, WINDOW_PX),
        LEVELS,
        TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            30,
            0.01,
        )?,
        0,
        1e-4,
    )?;
    Ok(status.iter().filter(|s| *s == 1).count())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::Flight;

    #[test]
    fn the_baseline_tracks_most_of_its_corners() {
        let flight = Flight::render(320, 240).unwrap();
        let (a, b) = (flight.pair(10).down, flight.pair(11).down);
        let (a, b) = (image(&a).unwrap(), image(&b).unwrap());
        let points = corners(&a).unwrap();
        assert_eq!(points.len(), POINTS as usize);
        let found = track(&a, &b, &points).unwrap();
        assert!(found >= 90, "{found} of {POINTS}");
    }
}
