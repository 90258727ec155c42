//! The operator's screens, as the node feeds them: the terminal console ([`crate::tui`]) and
//! the Foxglove live view ([`crate::live`]), each optional. Neither blocks the node: the
//! console copies a model its own thread draws, the live view queues per client.

use protocol::SimTime;
use protocol::foxglove::Severity;
use protocol::link::CameraFrame;
use protocol::link::diagnostics::{FrameDiagnostics, NavTransition};
use protocol::link::gcs_to_vehicle::{Guidance, OperatorCommand};
use protocol::link::vehicle_to_gcs::{Event, Telemetry};

use crate::live::LiveView;
use crate::station::Output;
use crate::tui::{Console, ConsoleAction};

/// The screens that are on.
#[derive(Default)]
pub struct Views {
    /// The terminal console.
    pub console: Option<Console>,
    /// The live view.
    pub live: Option<LiveView>,
}

/// What one pass of the node's loop gives the screens.
pub struct Step<'a> {
    /// The station's clock.
    pub now: SimTime,
    /// The guidance sent.
    pub guidance: &'a [Guidance],
    /// The frames' diagnostics.
    pub frames: &'a [FrameDiagnostics],
    /// The navigation's transitions.
    pub transitions: &'a [NavTransition],
    /// What the station said and did.
    pub outputs: &'a [Output],
    /// The command awaiting its acknowledgement.
    pub outstanding: Option<&'a OperatorCommand>,
}

/// The text of a station output, if it has one.
fn output_text(output: &Output) -> Option<(Severity, String)> {
    match output {
        Output::Say(text) => Some((Severity::Info, text.clone())),
        Output::ScriptDone => Some((Severity::Info, "script: done".into())),
        Output::ScriptFailed(f) => Some((
            Severity::Error,
            format!(
                "script failed at step {} `{}`: {}",
                f.step, f.text, f.reason
            ),
        )),
        Output::Send(_) | Output::Heartbeat(_) => None,
    }
}

impl Views {
    /// Whether the terminal console is on (the line prompt and status lines are off then).
    pub fn has_console(&self) -> bool {
        self.console.is_some()
    }

    /// The operator's next action on the console; pending forever without one.
    pub async fn action(&mut self) -> Option<ConsoleAction> {
        match self.console.as_mut() {
            Some(console) => console.action().await,
            None => std::future::pending().await,
        }
    }

    /// A telemetry message, handled at `arrival` (`None`: direct mode).
    pub fn telemetry(&mut self, telemetry: &Telemetry, arrival: Option<SimTime>) {
        if let Some(console) = &self.console {
            console.update(|m| m.on_telemetry(telemetry, arrival));
        }
        if let Some(live) = self.live.as_mut() {
            live.on_telemetry(telemetry);
        }
    }

    /// A vehicle event.
    pub fn event(&mut self, event: &Event) {
        if let Some(live) = self.live.as_mut() {
            live.on_event(event);
        }
    }

    /// A camera frame received.
    pub fn frame(&mut self, frame: &CameraFrame) {
        if let Some(live) = self.live.as_mut() {
            live.on_frame(frame);
        }
    }

    /// The link emulator's counters.
    pub fn link_stats(&mut self, stats: &serde_json::Value) {
        if let Some(console) = &self.console {
            console.update(|m| m.on_link_stats(stats));
        }
    }

    /// The end of a pass of the loop.
    pub fn step(&mut self, step: &Step<'_>) {
        if let Some(console) = &self.console {
            console.update(|m| {
                m.on_clock(step.now);
                for t in step.transitions {
                    m.on_transition(t.clone());
                }
                for g in step.guidance {
                    m.on_guidance(g);
                }
                for (_, text) in step.outputs.iter().filter_map(output_text) {
                    m.on_outcome(text);
                }
                m.on_outstanding(step.outstanding);
            });
        }
        if let Some(live) = self.live.as_mut() {
            for g in step.guidance {
                live.on_guidance(g);
            }
            for d in step.frames {
                live.on_diagnostics(d);
            }
            for t in step.transitions {
                live.on_transition(t);
            }
            for (severity, text) in step.outputs.iter().filter_map(output_text) {
                live.on_log(step.now, severity, text);
            }
        }
    }

    /// Gives the terminal back and stops the server.
    pub async fn close(self) {
        if let Some(console) = self.console
            && let Err(e) = console.close()
        {
            tracing::warn!(error = %e, "console");
        }
        if let Some(live) = self.live {
            live.stop().await;
        }
    }
}
