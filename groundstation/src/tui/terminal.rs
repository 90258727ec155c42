//! The console's only I/O: the terminal in raw mode on its alternate screen, restored on
//! drop and on panic, and a thread that reads the keys and redraws at about 10 Hz of wall
//! time (the refresh only: nothing else depends on it, but for telling that the station
//! clock has stopped). It never waits on the network: the node pushes model updates through
//! a `watch` channel and takes the operator's actions from an unbounded channel, and the
//! thread draws its own copy of the last model.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossterm::event::{self, Event};
use ratatui::Terminal;
use ratatui::backend::Backend;
use thiserror::Error;
use tokio::sync::{mpsc, watch};

use super::keys::{ConsoleAction, KeyMap};
use super::model::ConsoleModel;
use super::view::render;

/// How often the screen is redrawn, wall time.
pub const REDRAW_PERIOD: Duration = Duration::from_millis(100);

/// Why the console failed.
#[derive(Debug, Error)]
pub enum TuiError {
    /// The terminal could not be set up, read or drawn.
    #[error("terminal: {0}")]
    Io(#[from] io::Error),
    /// The console's thread panicked (the terminal was restored).
    #[error("the console's thread panicked")]
    Panicked,
}

/// Restores the terminal when dropped (ratatui's panic hook does it on a panic elsewhere).
struct RestoreOnDrop;

impl Drop for RestoreOnDrop {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

/// The node's side of the running console.
#[derive(Debug)]
pub struct Console {
    model: watch::Sender<ConsoleModel>,
    actions: mpsc::UnboundedReceiver<ConsoleAction>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<(), TuiError>>>,
}

impl Console {
    /// Takes over the terminal and starts drawing `model`. Fails when standard output is
    /// not a terminal that can do raw mode.
    pub fn start(model: ConsoleModel) -> Result<Self, TuiError> {
        let terminal = ratatui::try_init().inspect_err(|_| ratatui::restore())?;
        let restore = RestoreOnDrop;
        let (model_tx, model_rx) = watch::channel(model);
        let (actions_tx, actions) = mpsc::unbounded_channel();
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("console".into())
            .spawn(move || {
                let _restore = restore;
                let mut terminal = terminal;
                run(&mut terminal, wait_event, model_rx, &actions_tx, &stopped)
            })?;
        Ok(Self {
            model: model_tx,
            actions,
            stop,
            thread: Some(thread),
        })
    }

    /// Changes the model (e.g. `console.update(|m| m.on_clock(now))`); the screen shows it
    /// at its next redraw. Never waits for the screen longer than it takes to copy the model.
    pub fn update(&self, change: impl FnOnce(&mut ConsoleModel)) {
        self.model.send_modify(change);
    }

    /// The operator's next action; `None` once the console has stopped (after a quit, or an
    /// error that [`Console::close`] reports).
    pub async fn action(&mut self) -> Option<ConsoleAction> {
        self.actions.recv().await
    }

    /// Stops the console and gives the terminal back (waits up to a redraw period).
    pub fn close(mut self) -> Result<(), TuiError> {
        self.finish()
    }

    fn finish(&mut self) -> Result<(), TuiError> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.take() {
            Some(thread) => thread.join().map_err(|_| TuiError::Panicked)?,
            None => Ok(()),
        }
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        if let Err(e) = self.finish() {
            tracing::warn!(error = %e, "console");
        }
    }
}

/// The terminal's next event within `timeout`, if any.
fn wait_event(timeout: Duration) -> io::Result<Option<Event>> {
    if event::poll(timeout)? {
        event::read().map(Some)
    } else {
        Ok(None)
    }
}

/// Draws and reads keys until `stop`, a quit, or the node dropping its side. `next_event`
/// waits up to its argument for an event.
fn run<B: Backend>(
    terminal: &mut Terminal<B>,
    mut next_event: impl FnMut(Duration) -> io::Result<Option<Event>>,
    mut model_rx: watch::Receiver<ConsoleModel>,
    actions: &mpsc::UnboundedSender<ConsoleAction>,
    stop: &AtomicBool,
) -> Result<(), TuiError> {
    let mut keys = KeyMap::default();
    let mut model = model_rx.borrow_and_update().clone();
    let mut clock_moved = Instant::now();
    let mut next_draw = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        match model_rx.has_changed() {
            Ok(true) => {
                let before = model.now();
                model = model_rx.borrow_and_update().clone();
                if model.now() != before {
                    clock_moved = Instant::now();
                }
            }
            Ok(false) => {}
            Err(_) => return Ok(()),
        }
        if Instant::now() >= next_draw {
            terminal.draw(|f| render(f, &model, &keys, clock_moved.elapsed()))?;
            next_draw = Instant::now() + REDRAW_PERIOD;
        }
        match next_event(next_draw.saturating_duration_since(Instant::now()))? {
            Some(Event::Key(key)) => {
                if let Some(action) = keys.on_key(key)
                    && (actions.send(action).is_err() || action == ConsoleAction::Quit)
                {
                    return Ok(());
                }
                next_draw = Instant::now();
            }
            Some(Event::Resize(..)) => next_draw = Instant::now(),
            Some(_) | None => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::telemetry;
    use crate::tui::model::ConsoleSettings;
    use crossterm::event::{KeyCode, KeyEvent};
    use protocol::link::gcs_to_vehicle::Command;
    use protocol::link::vehicle_to_gcs::FlightMode;
    use ratatui::backend::TestBackend;
    use std::collections::VecDeque;

    fn key(c: char) -> Option<Event> {
        Some(Event::Key(KeyEvent::from(KeyCode::Char(c))))
    }

    fn screen(terminal: &Terminal<TestBackend>) -> String {
        let buffer = terminal.backend().buffer();
        buffer.content.iter().map(|c| c.symbol()).collect()
    }

    #[test]
    fn keys_become_actions_and_updates_reach_the_screen() {
        let settings = ConsoleSettings {
            link_lost_after: Duration::from_secs(1),
            eta_threshold_per_s: 0.25,
        };
        let (model_tx, model_rx) = watch::channel(ConsoleModel::new(settings));
        let (actions_tx, mut actions_rx) = mpsc::unbounded_channel();
        let mut terminal = Terminal::new(TestBackend::new(120, 36)).unwrap();
        let mut script: VecDeque<Option<Event>> =
            [key('a'), None, key('k'), key('y'), key('k'), key('n'), None]
                .into_iter()
                .collect();
        let stop = AtomicBool::new(false);
        let result = run(
            &mut terminal,
            |_| {
                // Between events: the node hands over telemetry, as it would at any time.
                let mut t = telemetry(5_000_000, FlightMode::Armed);
                t.altitude_m = 0.02;
                model_tx.send_modify(|m| m.on_telemetry(&t, Some(t.t_us)));
                Ok(script.pop_front().unwrap_or_else(|| key('q')))
            },
            model_rx,
            &actions_tx,
            &stop,
        );
        assert!(result.is_ok());
        let got: Vec<ConsoleAction> = std::iter::from_fn(|| actions_rx.try_recv().ok()).collect();
        assert_eq!(
            got,
            [
                ConsoleAction::Command(Command::Arm),
                ConsoleAction::Command(Command::Kill),
                ConsoleAction::Quit
            ]
        );
        // The last screen drawn: the telemetry pushed meanwhile, the cancelled kill.
        let last = screen(&terminal);
        assert!(last.contains("0.02 m"), "{last}");
        assert!(last.contains("kill cancelled"), "{last}");
    }

    #[test]
    fn the_loop_ends_when_the_node_drops_its_side() {
        let settings = ConsoleSettings {
            link_lost_after: Duration::from_secs(1),
            eta_threshold_per_s: 0.25,
        };
        let (model_tx, model_rx) = watch::channel(ConsoleModel::new(settings));
        let (actions_tx, _actions_rx) = mpsc::unbounded_channel();
        let mut terminal = Terminal::new(TestBackend::new(80, 24)).unwrap();
        let mut model_tx = Some(model_tx);
        let stop = AtomicBool::new(false);
        let mut polls = 0;
        let result = run(
            &mut terminal,
            |_| {
                polls += 1;
                model_tx = None;
                Ok(None)
            },
            model_rx,
            &actions_tx,
            &stop,
        );
        assert!(result.is_ok());
        assert_eq!(polls, 1);
    }
}
