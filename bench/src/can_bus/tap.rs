//! The frames a run's CAN node sent and heard, sorted for their two readers: the recording,
//! which keeps every one, and the bus model ([`BusTiming`]), which takes the bench's sensor
//! frames at their sample's time and the other nodes' frames as answers. The bench's other
//! frames (lockstep's wall-clock keep-alives, answers to a tool's GetNodeInfo) stay out of
//! the model: their number depends on the host's speed, and the model's figures must not.

use protocol::SimTime;
use protocol::can::CanFrame;
use protocol::dronecan::{CanId, TappedFrame};

use super::timing::{BusSummary, BusTiming};

/// A run's tap on its node.
#[derive(Debug)]
pub struct BusTap {
    timing: Option<BusTiming>,
    recording: bool,
    kept: Vec<TappedFrame>,
    heard: Vec<(u8, CanFrame)>,
}

impl BusTap {
    /// A tap feeding `timing` (none on the ideal bus), keeping the frames for a recording
    /// when `recording`.
    pub fn new(timing: Option<BusTiming>, recording: bool) -> Self {
        Self {
            timing,
            recording,
            kept: Vec::new(),
            heard: Vec::new(),
        }
    }

    /// Whether the node must tap its frames at all.
    pub fn is_needed(&self) -> bool {
        self.timing.is_some() || self.recording
    }

    /// Takes the frames the node tapped since the last call. With `sensors`, the frames it
    /// sent are sample k's, sent at time t; without, they stay out of the bus model.
    pub fn collect(&mut self, frames: Vec<TappedFrame>, sensors: Option<(u64, SimTime)>) {
        if let Some(timing) = self.timing.as_mut() {
            let mut sent = Vec::new();
            for tapped in &frames {
                if tapped.sent {
                    sent.push(tapped.frame);
                } else {
                    let source = CanId::from_raw(tapped.frame.id())
                        .ok()
                        .and_then(|id| id.source())
                        .map_or(0, |n| n.value());
                    self.heard.push((source, tapped.frame));
                }
            }
            if let Some((k, t)) = sensors {
                timing.sensors(k, t.as_micros(), &sent);
            }
        }
        if self.recording {
            self.kept.extend(frames);
        }
    }

    /// Lockstep: the frames heard so far are the vehicle's answer to sample `k`; the sample
    /// from which its command can drive the rotors, on this bus.
    pub fn answer(&mut self, k: u64) -> Option<u64> {
        let timing = self.timing.as_mut()?;
        let heard = std::mem::take(&mut self.heard);
        timing.answer(k, &heard)
    }

    /// Real time: the frames heard so far, heard at `t`.
    pub fn heard_at(&mut self, t: SimTime) {
        if let Some(timing) = self.timing.as_mut() {
            let heard = std::mem::take(&mut self.heard);
            timing.heard(t.as_micros(), &heard);
        }
    }

    /// The frames kept for the recording since the last call.
    pub fn take_recorded(&mut self) -> Vec<TappedFrame> {
        std::mem::take(&mut self.kept)
    }

    /// The bus's figures over a run of `duration`.
    pub fn finish(self, duration: SimTime) -> Option<BusSummary> {
        self.timing.map(|t| t.finish(duration.as_micros()))
    }
}
