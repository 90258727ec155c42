//! The camera frame decoder (`protocol::link::camera_frame`): any bytes give a frame or an
//! error; a decoded frame encodes to the bytes it came from (the reserved bytes 6–7
//! zeroed), and `message_time` on a camera topic reads its capture time.

#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::SimTime;
use protocol::link::codec::message_time;
use protocol::link::{CameraFrame, CameraId, Intrinsics, LinkTopic};

fn seeds() -> Vec<Vec<u8>> {
    [
        (CameraId::Front, 4, 3),
        (CameraId::Down, 1, 1),
        (CameraId::Down, 0, 5),
    ]
    .into_iter()
    .map(|(camera, width, height)| {
        CameraFrame {
            camera,
            seq: 7,
            capture: SimTime::from_micros(33_333),
            width,
            height,
            intrinsics: Intrinsics {
                fx_px: 120.0,
                fy_px: 120.0,
                cx_px: 80.0,
                cy_px: 60.0,
            },
            pixels: (0..usize::from(width) * usize::from(height))
                .map(|i| i as u8)
                .collect(),
        }
        .encode()
    })
    .collect()
}

fuzz_target!(
    init: {
        tauflow_fuzz::write_seeds(seeds);
    },
    |data: &[u8]| {
        let decoded = CameraFrame::decode(data);
        let stamp = message_time(LinkTopic::Camera(CameraId::Down), data);
        assert_eq!(decoded.is_ok(), stamp.is_ok());
        let Ok(frame) = decoded else {
            return;
        };
        assert_eq!(stamp.unwrap(), frame.capture);
        let mut expected = data.to_vec();
        expected[6..8].fill(0);
        assert_eq!(frame.encode(), expected);
    }
);
