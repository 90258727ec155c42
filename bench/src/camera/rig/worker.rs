//! One camera of the rig on a thread of its own, kept for the rig's life: the rig hands it
//! each capture's pose and renders the other camera meanwhile. Waking a waiting thread costs
//! less than starting one a capture, and the thread's renderer stays warm in its core's
//! caches.

use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;

use protocol::link::CameraFrame;
use protocol::link::bench::VehicleTruth;

use super::{Camera, CameraError, World};

/// A capture for the thread: the pose and the frame's number.
struct Job {
    truth: VehicleTruth,
    seq: u32,
}

/// A [`Camera`] rendering on its own thread, one frame a [`Worker::start`].
#[derive(Debug)]
pub(super) struct Worker {
    /// Closed on drop, which ends the thread.
    jobs: Option<mpsc::Sender<Job>>,
    frames: mpsc::Receiver<Result<CameraFrame, CameraError>>,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts `camera`'s thread, looking at `world`.
    pub(super) fn spawn(mut camera: Camera, world: Arc<World>) -> Result<Self, CameraError> {
        let (jobs, incoming) = mpsc::channel::<Job>();
        let (done, frames) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name(format!("render {}", camera.model.mount.name()))
            .spawn(move || {
                for Job { truth, seq } in incoming {
                    if done.send(camera.frame(&world, &truth, seq)).is_err() {
                        return;
                    }
                }
            })
            .map_err(|e| CameraError::Thread(e.to_string()))?;
        Ok(Self {
            jobs: Some(jobs),
            frames,
            thread: Some(thread),
        })
    }

    /// Starts rendering frame `seq` at `truth`; [`Worker::finish`] takes it.
    pub(super) fn start(&self, truth: &VehicleTruth, seq: u32) {
        if let Some(jobs) = &self.jobs {
            // A send fails only when the thread has ended: `finish` says why.
            let _ = jobs.send(Job { truth: *truth, seq });
        }
    }

    /// The frame [`Worker::start`] started. A panic on the thread is resumed here.
    pub(super) fn finish(&mut self) -> Result<CameraFrame, CameraError> {
        if let Ok(frame) = self.frames.recv() {
            return frame;
        }
        // The thread ended while its jobs were open: only a panic ends it so.
        if let Some(Err(panic)) = self.thread.take().map(JoinHandle::join) {
            std::panic::resume_unwind(panic);
        }
        Err(CameraError::Thread("the render thread has ended".into()))
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(thread) = self.thread.take() {
            // Its panic, if any, was resumed by `finish` or has nobody to go to.
            let _ = thread.join();
        }
    }
}
