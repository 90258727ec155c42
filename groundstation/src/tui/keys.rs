//! The console's keys, pure: a key press into a command for the vehicle or a UI action.
//! `k` (kill) cuts the motors even in flight, so it asks first: `y` then kills, any other
//! key cancels. Ctrl-C quits too (raw mode turns it into a key, not a signal).

use crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use protocol::link::gcs_to_vehicle::Command;

use crate::script::DEFAULT_TAKE_OFF_ALTITUDE_M;

/// What the operator asked the node for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConsoleAction {
    /// Issue a command to the vehicle (through the station's checks).
    Command(Command),
    /// Leave the ground station.
    Quit,
}

/// The keys and what they do, for the command bar and the help.
pub const KEYS: [(&str, &str); 7] = [
    ("a", "arm"),
    ("t", "take off 1.0 m"),
    ("s", "start"),
    ("x", "stop"),
    ("k", "kill"),
    ("?", "help"),
    ("q", "quit"),
];

/// A line for the operator after a key that did nothing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Notice {
    /// The kill was not confirmed.
    KillCancelled,
    /// A key that means nothing.
    Unknown(String),
}

impl std::fmt::Display for Notice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Notice::KillCancelled => f.write_str("kill cancelled"),
            Notice::Unknown(key) => write!(f, "no command on `{key}`: ? for help"),
        }
    }
}

/// The keyboard's state: a kill awaiting confirmation, the help shown, the last notice.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct KeyMap {
    confirming_kill: bool,
    help: bool,
    notice: Option<Notice>,
}

impl KeyMap {
    /// Whether a kill awaits `y`.
    pub fn confirming_kill(&self) -> bool {
        self.confirming_kill
    }

    /// Whether the help is shown.
    pub fn help_shown(&self) -> bool {
        self.help
    }

    /// The notice from the last key, if any.
    pub fn notice(&self) -> Option<&Notice> {
        self.notice.as_ref()
    }

    /// Takes one key event; the action for the node, if any. Only presses count (not
    /// repeats or releases: holding a key sends one command).
    pub fn on_key(&mut self, key: KeyEvent) -> Option<ConsoleAction> {
        if key.kind != KeyEventKind::Press {
            return None;
        }
        self.notice = None;
        if key.modifiers.contains(KeyModifiers::CONTROL) {
            return match key.code {
                KeyCode::Char('c' | 'C') => Some(ConsoleAction::Quit),
                _ => None,
            };
        }
        let ch = match key.code {
            KeyCode::Char(c) => Some(c.to_ascii_lowercase()),
            _ => None,
        };
        if std::mem::take(&mut self.confirming_kill) {
            if ch == Some('y') {
                return Some(ConsoleAction::Command(Command::Kill));
            }
            self.notice = Some(Notice::KillCancelled);
            return None;
        }
        if std::mem::take(&mut self.help) && matches!(key.code, KeyCode::Esc | KeyCode::Char('?')) {
            return None;
        }
        let command = |c| Some(ConsoleAction::Command(c));
        match ch {
            Some('a') => command(Command::Arm),
            Some('t') => command(Command::TakeOff {
                altitude_m: DEFAULT_TAKE_OFF_ALTITUDE_M,
            }),
            Some('s') => command(Command::Start),
            Some('x') => command(Command::Stop),
            Some('k') => {
                self.confirming_kill = true;
                None
            }
            Some('?') => {
                self.help = true;
                None
            }
            Some('q') => Some(ConsoleAction::Quit),
            Some(c) => {
                self.notice = Some(Notice::Unknown(c.to_string()));
                None
            }
            None => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn press(c: char) -> KeyEvent {
        KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE)
    }

    #[test]
    fn command_keys_give_commands() {
        let mut keys = KeyMap::default();
        let cases = [
            ('a', Some(ConsoleAction::Command(Command::Arm))),
            (
                't',
                Some(ConsoleAction::Command(Command::TakeOff { altitude_m: 1.0 })),
            ),
            ('s', Some(ConsoleAction::Command(Command::Start))),
            ('S', Some(ConsoleAction::Command(Command::Start))),
            ('x', Some(ConsoleAction::Command(Command::Stop))),
            ('q', Some(ConsoleAction::Quit)),
        ];
        for (c, action) in cases {
            assert_eq!(keys.on_key(press(c)), action, "{c}");
        }
        let ctrl_c = KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL);
        assert_eq!(keys.on_key(ctrl_c), Some(ConsoleAction::Quit));
    }

    #[test]
    fn kill_asks_for_confirmation() {
        let mut keys = KeyMap::default();
        assert_eq!(keys.on_key(press('k')), None);
        assert!(keys.confirming_kill());
        assert_eq!(
            keys.on_key(press('y')),
            Some(ConsoleAction::Command(Command::Kill))
        );
        assert!(!keys.confirming_kill());
        // Anything else cancels, even a command key, which is not taken either.
        for other in [press('n'), press('a'), KeyEvent::from(KeyCode::Enter)] {
            assert_eq!(keys.on_key(press('k')), None);
            assert_eq!(keys.on_key(other), None);
            assert!(!keys.confirming_kill());
            assert_eq!(keys.notice(), Some(&Notice::KillCancelled));
        }
        // A cancelled kill leaves nothing pending: `y` alone does nothing.
        assert_eq!(keys.on_key(press('y')), None);
        assert_eq!(keys.notice(), Some(&Notice::Unknown("y".into())));
        // A key release is not a key press.
        keys.on_key(press('k'));
        let release = KeyEvent {
            kind: KeyEventKind::Release,
            ..press('k')
        };
        assert_eq!(keys.on_key(release), None);
        assert!(keys.confirming_kill());
        assert_eq!(
            keys.on_key(press('Y')),
            Some(ConsoleAction::Command(Command::Kill))
        );
    }

    #[test]
    fn help_toggles_and_other_keys_still_work_under_it() {
        let mut keys = KeyMap::default();
        assert_eq!(keys.on_key(press('?')), None);
        assert!(keys.help_shown());
        assert_eq!(keys.on_key(press('?')), None);
        assert!(!keys.help_shown());
        keys.on_key(press('?'));
        assert_eq!(keys.on_key(KeyEvent::from(KeyCode::Esc)), None);
        assert!(!keys.help_shown());
        keys.on_key(press('?'));
        assert_eq!(
            keys.on_key(press('a')),
            Some(ConsoleAction::Command(Command::Arm))
        );
        assert!(!keys.help_shown());
    }

    #[test]
    fn the_key_list_names_every_key_handled() {
        for (key, _) in KEYS {
            let mut keys = KeyMap::default();
            let c = key.chars().next().unwrap_or(' ');
            keys.on_key(press(c));
            assert_eq!(keys.notice(), None, "{key}");
        }
    }
}
