//! The console's screen, pure: one frame drawn from the [`ConsoleModel`] and the keyboard's
//! state. Panels: the vehicle, the navigation, the link (with a red LINK LOST banner across
//! the screen when it is lost), the measurements with their last 20 s plotted, the log of
//! the operator's commands, and the keys.

use std::time::Duration;

use protocol::link::gcs_to_vehicle::{Alarms, NavState};
use protocol::link::vehicle_to_gcs::Failsafe;
use ratatui::Frame;
use ratatui::layout::{Alignment, Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Chart, Clear, Dataset, GraphType, Paragraph, Wrap};

use super::keys::{KEYS, KeyMap};
use super::model::{ConsoleModel, HISTORY_S, History, LinkState, OutcomeKind};
use crate::script::{command_text, mode_name, nav_state_name};
use crate::status::failsafe_name;

const LABEL: Style = Style::new().fg(Color::Gray);
const VALUE: Style = Style::new().add_modifier(Modifier::BOLD);
const MEASURED: Style = Style::new().fg(Color::Cyan);
const REFERENCE: Style = Style::new().fg(Color::Yellow);
const ALERT: Style = Style::new()
    .fg(Color::White)
    .bg(Color::Red)
    .add_modifier(Modifier::BOLD);

/// Draws the whole screen. `clock_still_for` is how long the station clock has not moved,
/// in wall time (measured by the terminal): past `link_lost_after` the link is shown lost
/// even though no telemetry is late on a clock that stopped with it (direct mode, or a
/// bench gone).
pub fn render(frame: &mut Frame, model: &ConsoleModel, keys: &KeyMap, clock_still_for: Duration) {
    let banner = banner(model, clock_still_for);
    // The panels, the log and the keys keep their height; the plots take the rest.
    let banner_rows = if banner.is_some() { 3 } else { 0 };
    let panel_rows = 9;
    let log_rows = if frame.area().height >= 30 { 6 } else { 4 };
    let plot_rows = frame
        .area()
        .height
        .saturating_sub(1 + banner_rows + panel_rows + log_rows + 1);
    let [title, banner_area, panels, measurements, log, bar] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(banner_rows),
        Constraint::Length(panel_rows),
        Constraint::Length(plot_rows),
        Constraint::Length(log_rows),
        Constraint::Length(1),
    ])
    .areas(frame.area());
    frame.render_widget(title_line(model), title);
    if let Some(b) = banner {
        frame.render_widget(b, banner_area);
    }
    let [vehicle, navigation, link] = Layout::horizontal([Constraint::Fill(1); 3]).areas(panels);
    frame.render_widget(vehicle_panel(model), vehicle);
    frame.render_widget(navigation_panel(model), navigation);
    let stopped = clock_still_for > model.settings().link_lost_after;
    frame.render_widget(link_panel(model, stopped), link);
    render_measurements(frame, model, measurements);
    render_log(frame, model, log);
    frame.render_widget(command_bar(model, keys), bar);
    if keys.confirming_kill() {
        popup(frame, kill_prompt(), 60, 5);
    } else if keys.help_shown() {
        popup(frame, help(), 56, KEYS.len() as u16 + 5);
    }
}

fn title_line(model: &ConsoleModel) -> Line<'static> {
    let clock = match model.now() {
        Some(t) => format!("t {:.3} s", t.as_secs_f64()),
        None => "waiting for the station clock".into(),
    };
    Line::from(vec![
        Span::styled(" tauflow ground station ", VALUE.fg(Color::Cyan)),
        Span::styled(format!("│ {clock}"), LABEL),
    ])
}

/// The red banner when the link is lost, a yellow one before any telemetry.
fn banner(model: &ConsoleModel, clock_still_for: Duration) -> Option<Paragraph<'static>> {
    let bound = model.settings().link_lost_after;
    let (style, head, detail) = match model.link_state() {
        LinkState::Lost => (
            ALERT,
            "LINK LOST",
            format!(
                "no telemetry for {:.1} s (bound {:.1} s)",
                model.telemetry_age().unwrap_or_default().as_secs_f64(),
                bound.as_secs_f64()
            ),
        ),
        LinkState::Up if clock_still_for > bound => (
            ALERT,
            "LINK LOST",
            format!(
                "nothing received for {:.1} s (wall clock)",
                clock_still_for.as_secs_f64()
            ),
        ),
        LinkState::NoTelemetry => (
            Style::new()
                .fg(Color::Black)
                .bg(Color::Yellow)
                .add_modifier(Modifier::BOLD),
            "NO TELEMETRY YET",
            "waiting for the vehicle".to_owned(),
        ),
        LinkState::Up => return None,
    };
    Some(
        Paragraph::new(vec![
            Line::from(""),
            Line::from(format!("▶▶  {head}  ◀◀   {detail}")),
        ])
        .style(style)
        .alignment(Alignment::Center),
    )
}

fn row(label: &str, value: Span<'static>) -> Line<'static> {
    Line::from(vec![Span::styled(format!("{label:<10}"), LABEL), value])
}

fn panel(title: &str) -> Block<'static> {
    Block::bordered().title(Span::styled(format!(" {title} "), VALUE))
}

fn vehicle_panel(model: &ConsoleModel) -> Paragraph<'static> {
    let Some(t) = model.telemetry() else {
        return Paragraph::new("no telemetry yet").block(panel("Vehicle"));
    };
    let [roll, pitch, yaw] = t.attitude_rad.map(f64::to_degrees);
    let failsafe = Span::styled(
        failsafe_name(t.failsafe),
        if t.failsafe == Failsafe::None {
            VALUE
        } else {
            ALERT
        },
    );
    let armed = if t.armed {
        Span::styled("ARMED", VALUE.fg(Color::Green))
    } else {
        Span::styled("DISARMED", VALUE.fg(Color::Gray))
    };
    Paragraph::new(vec![
        row(
            "mode",
            Span::styled(upper(mode_name(t.mode)), VALUE.fg(Color::Cyan)),
        ),
        row("armed", armed),
        row("failsafe", failsafe),
        row(
            "altitude",
            Span::styled(
                format!(
                    "{:.2} m  (climb {:+.2} m/s)",
                    t.altitude_m, t.vertical_speed_m_s
                ),
                VALUE,
            ),
        ),
        row(
            "attitude",
            Span::styled(
                format!("roll {roll:.1}° pitch {pitch:.1}° yaw {yaw:.1}°"),
                VALUE,
            ),
        ),
    ])
    .wrap(Wrap { trim: true })
    .block(panel("Vehicle"))
}

fn upper(name: &str) -> String {
    name.replace('_', " ").to_ascii_uppercase()
}

fn state_name(state: NavState) -> String {
    upper(nav_state_name(state))
}

/// The alarms as badges: lit when raised.
fn badges(alarms: Alarms) -> Vec<Span<'static>> {
    let lit = Style::new()
        .fg(Color::Black)
        .bg(Color::LightRed)
        .add_modifier(Modifier::BOLD);
    let off = Style::new().fg(Color::DarkGray);
    [
        ("S_o", alarms.s_o),
        ("S1", alarms.s1),
        ("S2", alarms.s2),
        ("S3", alarms.s3),
        ("S4", alarms.s4),
    ]
    .into_iter()
    .flat_map(|(name, on)| {
        [
            Span::styled(format!(" {name} "), if on { lit } else { off }),
            Span::raw(" "),
        ]
    })
    .collect()
}

fn navigation_panel(model: &ConsoleModel) -> Paragraph<'static> {
    let guidance = model.guidance();
    let state = guidance
        .map(|g| g.state)
        .or(model.transitions().last().map(|t| t.to));
    let mut lines = vec![row(
        "state",
        Span::styled(
            state.map_or_else(|| "—".into(), state_name),
            VALUE.fg(Color::Cyan),
        ),
    )];
    match model.transitions().last() {
        Some(tr) => {
            let ago = model
                .now()
                .map(|now| now.saturating_since(tr.t_us).as_secs_f64())
                .unwrap_or_default();
            lines.push(row(
                "last",
                Span::styled(
                    format!("{} → {}", state_name(tr.from), state_name(tr.to)),
                    VALUE,
                ),
            ));
            lines.push(row(
                "cause",
                Span::styled(
                    format!(
                        "{} at {:.1} s ({ago:.1} s ago)",
                        tr.cause,
                        tr.t_us.as_secs_f64()
                    ),
                    VALUE,
                ),
            ));
        }
        None => lines.push(row("last", Span::styled("no transition yet", LABEL))),
    }
    let mut alarms = vec![Span::styled(format!("{:<10}", "alarms"), LABEL)];
    alarms.extend(badges(guidance.map(|g| g.alarms).unwrap_or_default()));
    lines.push(Line::from(alarms));
    if let Some(g) = guidance {
        lines.push(row(
            "climb ref",
            Span::styled(format!("{:+.2} m/s", g.climb_rate_ref_m_s), VALUE),
        ));
    }
    Paragraph::new(lines)
        .wrap(Wrap { trim: true })
        .block(panel("Navigation"))
}

fn millis(d: Duration) -> String {
    format!("{} ms", d.as_millis())
}

/// The link's figures; `clock_stopped`: the station clock has stood still too long.
fn link_panel(model: &ConsoleModel, clock_stopped: bool) -> Paragraph<'static> {
    let (status, style) = match model.link_state() {
        LinkState::Up if clock_stopped => ("LINK LOST (no data)", ALERT),
        LinkState::Up => ("UP", VALUE.fg(Color::Green)),
        LinkState::Lost => ("LINK LOST", ALERT),
        LinkState::NoTelemetry => ("no telemetry yet", VALUE.fg(Color::Yellow)),
    };
    let count = model.telemetry_count();
    let mut lines = vec![
        row("link", Span::styled(status, style)),
        row(
            "latency",
            Span::styled(
                model
                    .latency()
                    .map_or_else(|| "— (no bench clock)".into(), millis),
                VALUE,
            ),
        ),
        row(
            "age",
            Span::styled(
                model.telemetry_age().map_or_else(|| "—".into(), millis),
                VALUE,
            ),
        ),
        row(
            "loss",
            Span::styled(
                format!(
                    "{:.1} % ({} of {} telemetry)",
                    100.0 * count.loss_ratio(),
                    count.missing,
                    count.received + count.missing
                ),
                VALUE,
            ),
        ),
    ];
    // The emulator's own counters, per direction: "downlink 90/100 delivered, ...".
    if let Some(bench) = model.bench_link() {
        let directions = bench.strip_prefix("link | ").unwrap_or(bench);
        for d in directions.split(" | ") {
            let (label, rest) = match d.split_once(' ') {
                Some(("downlink", rest)) => ("bench ↓", rest),
                Some(("uplink", rest)) => ("bench ↑", rest),
                _ => ("bench", d),
            };
            lines.push(row(label, Span::styled(rest.to_owned(), LABEL)));
        }
    }
    Paragraph::new(lines)
        .wrap(Wrap { trim: true })
        .block(panel("Link"))
}

fn value_or_dash(value: Option<f64>, precision: usize) -> String {
    value.map_or_else(|| "—".into(), |v| format!("{v:.precision$}"))
}

fn render_measurements(frame: &mut Frame, model: &ConsoleModel, area: Rect) {
    let block = panel("Measurements");
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let [text, plots] = Layout::vertical([Constraint::Length(1), Constraint::Min(0)]).areas(inner);
    let g = model.guidance();
    let eps = model.settings().eta_threshold_per_s;
    let eta = g.and_then(|g| g.eta_per_s);
    let eta_style = if eta.is_some_and(|e| e > eps) {
        ALERT
    } else {
        MEASURED.add_modifier(Modifier::BOLD)
    };
    let mut spans = vec![
        Span::styled("η ", LABEL),
        Span::styled(format!("{} /s", value_or_dash(eta, 2)), eta_style),
        Span::styled(format!(" (ε_obs {eps:.2} /s)   "), LABEL),
    ];
    for (name, flow, reference) in [
        (
            "flow x",
            g.and_then(|g| g.flow_x_px_s),
            g.map(|g| g.flow_ref_x_px_s),
        ),
        (
            "flow y",
            g.and_then(|g| g.flow_y_px_s),
            g.map(|g| g.flow_ref_y_px_s),
        ),
    ] {
        spans.extend([
            Span::styled(format!("{name} "), LABEL),
            Span::styled(
                format!("{} px/s", value_or_dash(flow, 1)),
                MEASURED.add_modifier(Modifier::BOLD),
            ),
            Span::styled(" ref ", LABEL),
            Span::styled(value_or_dash(reference, 1), REFERENCE),
            Span::raw("   "),
        ]);
    }
    if let (Some(g), Some(now)) = (g, model.now()) {
        spans.push(Span::styled(
            format!("guidance {} ago", millis(now.saturating_since(g.t_us))),
            LABEL,
        ));
    }
    frame.render_widget(Line::from(spans), text);

    let h = model.histories();
    let end_s = model.now().map_or(0.0, |t| t.as_secs_f64());
    let [eta_area, x_area, y_area, alt_area] =
        Layout::horizontal([Constraint::Fill(1); 4]).areas(plots);
    let threshold = [(end_s - HISTORY_S, eps), (end_s, eps)];
    let plots = [
        (
            "η /s · ε_obs",
            eta_area,
            vec![(&h.eta_per_s, MEASURED)],
            Some(&threshold[..]),
        ),
        (
            "flow x px/s · ref",
            x_area,
            vec![(&h.flow_x_px_s, MEASURED), (&h.flow_ref_x_px_s, REFERENCE)],
            None,
        ),
        (
            "flow y px/s · ref",
            y_area,
            vec![(&h.flow_y_px_s, MEASURED), (&h.flow_ref_y_px_s, REFERENCE)],
            None,
        ),
        (
            "altitude m",
            alt_area,
            vec![(&h.altitude_m, MEASURED)],
            None,
        ),
    ];
    for (title, area, series, line) in plots {
        render_plot(frame, area, title, end_s, &series, line);
    }
}

/// One plot of the last [`HISTORY_S`] up to `end_s`, with an optional threshold line, its
/// value axis fitted to what it shows.
fn render_plot(
    frame: &mut Frame,
    area: Rect,
    title: &str,
    end_s: f64,
    series: &[(&History, Style)],
    threshold: Option<&[(f64, f64)]>,
) {
    let points: Vec<Vec<(f64, f64)>> = series.iter().map(|(h, _)| h.points()).collect();
    let ranges = series
        .iter()
        .filter_map(|(h, _)| h.range())
        .chain(threshold.into_iter().flatten().map(|&(_, v)| (v, v)));
    let (lo, hi) = ranges
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)))
        .unwrap_or((0.0, 0.0));
    let pad = ((hi - lo) * 0.1).max(0.05);
    let (lo, hi) = (lo - pad, hi + pad);
    let mut datasets: Vec<Dataset> = series
        .iter()
        .zip(&points)
        .map(|((_, style), p)| {
            Dataset::default()
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(*style)
                .data(p)
        })
        .collect();
    if let Some(line) = threshold {
        datasets.push(
            Dataset::default()
                .marker(Marker::Dot)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(Color::Red))
                .data(line),
        );
    }
    let chart = Chart::new(datasets)
        .block(Block::bordered().title(Span::styled(title.to_owned(), LABEL)))
        .x_axis(
            Axis::default()
                .bounds([end_s - HISTORY_S, end_s])
                .labels([format!("-{HISTORY_S:.0} s"), "now".into()])
                .style(LABEL),
        )
        .y_axis(
            Axis::default()
                .bounds([lo, hi])
                .labels([format!("{lo:.2}"), format!("{hi:.2}")])
                .style(LABEL),
        );
    frame.render_widget(chart, area);
}

fn render_log(frame: &mut Frame, model: &ConsoleModel, area: Rect) {
    let block = panel("Log");
    let rows = usize::from(block.inner(area).height);
    let mut lines: Vec<Line> = model
        .log()
        .rev()
        .take(rows)
        .map(|l| {
            let style = match l.kind {
                OutcomeKind::Sent => Style::new().fg(Color::Cyan),
                OutcomeKind::Acked => Style::new().fg(Color::Green),
                OutcomeKind::Refused | OutcomeKind::Failed => Style::new().fg(Color::LightRed),
                OutcomeKind::Info => Style::new(),
            };
            Line::from(vec![
                Span::styled(format!("{:>9.3} s  ", l.t_us.as_secs_f64()), LABEL),
                Span::styled(l.text.clone(), style),
            ])
        })
        .collect();
    lines.reverse();
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

fn command_bar(model: &ConsoleModel, keys: &KeyMap) -> Line<'static> {
    if keys.confirming_kill() {
        return Line::styled(
            " KILL? y kills the motors at once, even in flight; any other key cancels",
            ALERT,
        );
    }
    let key_style = Style::new().fg(Color::Black).bg(Color::Gray);
    let mut spans: Vec<Span> = KEYS
        .iter()
        .flat_map(|(key, what)| {
            [
                Span::styled(format!(" {key} "), key_style),
                Span::raw(format!(" {what}  ")),
            ]
        })
        .collect();
    if let Some(notice) = keys.notice() {
        spans.push(Span::styled(
            format!("│ {notice} "),
            Style::new().fg(Color::Yellow),
        ));
    }
    if let (Some(c), Some(now)) = (model.outstanding(), model.now()) {
        spans.push(Span::styled(
            format!(
                "│ awaiting ack of #{} {} for {}",
                c.seq,
                command_text(&c.command),
                millis(now.saturating_since(c.t_us))
            ),
            Style::new().fg(Color::Yellow),
        ));
    }
    Line::from(spans)
}

fn kill_prompt() -> Paragraph<'static> {
    Paragraph::new(vec![
        Line::from("KILL cuts the motors at once, even in flight."),
        Line::from(""),
        Line::from("y: kill now      any other key: cancel"),
    ])
    .alignment(Alignment::Center)
    .style(ALERT)
    .block(Block::bordered().title(" confirm kill "))
}

fn help() -> Paragraph<'static> {
    let mut lines: Vec<Line> = KEYS
        .iter()
        .map(|(key, what)| {
            Line::from(vec![
                Span::styled(format!("  {key}  "), VALUE),
                Span::raw(*what),
            ])
        })
        .collect();
    lines.push(Line::from(""));
    lines.push(Line::styled(
        "  kill asks for y; Ctrl-C quits as q does",
        LABEL,
    ));
    Paragraph::new(lines).block(Block::bordered().title(" keys (? or Esc closes) "))
}

/// Draws `widget` in a box of `width` × `height` cells at the centre, over what is there.
fn popup(frame: &mut Frame, widget: Paragraph<'static>, width: u16, height: u16) {
    let area = frame.area();
    let (w, h) = (width.min(area.width), height.min(area.height));
    let rect = Rect::new(
        area.x + (area.width - w) / 2,
        area.y + (area.height - h) / 2,
        w,
        h,
    );
    frame.render_widget(Clear, rect);
    frame.render_widget(widget, rect);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::telemetry;
    use crate::tui::model::ConsoleSettings;
    use crate::tui::testing::guidance;
    use crossterm::event::{KeyCode, KeyEvent};
    use protocol::SimTime;
    use protocol::link::CameraId;
    use protocol::link::diagnostics::NavTransition;
    use protocol::link::vehicle_to_gcs::FlightMode;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use ratatui::buffer::Buffer;

    const SETTINGS: ConsoleSettings = ConsoleSettings {
        link_lost_after: Duration::from_secs(1),
        eta_threshold_per_s: 0.25,
    };

    /// Hovering at 1.0 m in Frontal with S_o raised, η 0.31, telemetry 100 ms late.
    fn frontal() -> ConsoleModel {
        let mut m = ConsoleModel::new(SETTINGS);
        for k in 0..50u64 {
            let mut t = telemetry(10_000_000 + k * 20_000, FlightMode::Hovering);
            t.seq = 500 + k;
            t.altitude_m = 1.0;
            t.attitude_rad = [0.0, 2.0_f64.to_radians(), -90.0_f64.to_radians()];
            m.on_telemetry(&t, Some(t.t_us + Duration::from_millis(100)));
        }
        m.on_transition(NavTransition {
            t_us: SimTime::from_micros(9_000_000),
            from: NavState::Hover,
            to: NavState::Frontal,
            cause: "Start".into(),
        });
        for k in 0..30u64 {
            m.on_guidance(&guidance(10_000_000 + k * 33_333, CameraId::Front));
            m.on_guidance(&guidance(10_010_000 + k * 33_333, CameraId::Down));
        }
        m.on_outcome("sending command 4: start");
        m.on_outcome("command 4 accepted");
        m
    }

    fn draw(model: &ConsoleModel, keys: &KeyMap, clock_still_for: Duration) -> Buffer {
        let mut terminal = Terminal::new(TestBackend::new(140, 40)).unwrap();
        terminal
            .draw(|f| render(f, model, keys, clock_still_for))
            .unwrap();
        terminal.backend().buffer().clone()
    }

    fn text(buffer: &Buffer) -> String {
        let area = buffer.area;
        (area.top()..area.bottom())
            .map(|y| {
                (area.left()..area.right())
                    .map(|x| buffer[(x, y)].symbol())
                    .collect::<String>()
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// The cell where `needle` starts on the screen.
    fn find(buffer: &Buffer, needle: &str) -> Option<(u16, u16)> {
        let area = buffer.area;
        (area.top()..area.bottom()).find_map(|y| {
            let line: Vec<&str> = (area.left()..area.right())
                .map(|x| buffer[(x, y)].symbol())
                .collect();
            let joined = line.concat();
            let byte = joined.find(needle)?;
            // Cells hold one symbol each: count the symbols before the byte offset.
            let mut len = 0;
            let col = line.iter().take_while(|s| {
                len += s.len();
                len <= byte
            });
            Some((area.left() + col.count() as u16, y))
        })
    }

    #[test]
    fn a_known_state_shows_every_panel() {
        let mut m = frontal();
        m.on_link_stats(&serde_json::json!({
            "downlink": {"topics": {"telemetry": {
                "sent": 100, "delivered": 90,
                "dropped": {"loss": 5, "burst": 5, "queue_full": 0},
                "latency": {"p50_ms": 150.2, "p99_ms": 210.0}}}},
            "uplink": {"topics": {}}
        }));
        let screen = draw(&m, &KeyMap::default(), Duration::ZERO);
        let s = text(&screen);
        for expected in [
            "HOVERING",
            "ARMED",
            "1.00 m",
            "pitch 2.0°",
            "yaw -90.0°",
            "FRONTAL",
            "HOVER → FRONTAL",
            "Start at 9.0 s",
            "S_o",
            "S4",
            "η",
            "0.31 /s",
            "ε_obs 0.25 /s",
            "-58.0 px/s",
            "ref -60.0",
            "100 ms",
            "0.0 % (0 of 50 telemetry)",
            "bench ↓",
            "10.0 % lost",
            "sending command 4: start",
            "command 4 accepted",
            "a  arm",
            "k  kill",
            "q  quit",
        ] {
            assert!(s.contains(expected), "missing {expected:?} in\n{s}");
        }
        assert!(!s.contains("LINK LOST"), "{s}");
        // S_o is lit, S1 is not.
        let lit = |name| find(&screen, name).map(|(x, y)| screen[(x, y)].bg);
        assert_eq!(lit(" S_o "), Some(Color::LightRed));
        assert_eq!(lit(" S1 "), Some(Color::Reset));
    }

    #[test]
    fn link_lost_shows_only_when_lost() {
        let mut m = frontal();
        let last = m.telemetry().map(|t| t.t_us).unwrap_or_default();
        m.on_clock(last + Duration::from_millis(1_000));
        let s = text(&draw(&m, &KeyMap::default(), Duration::ZERO));
        assert!(!s.contains("LINK LOST"), "{s}");
        m.on_clock(last + Duration::from_millis(1_500));
        let s = text(&draw(&m, &KeyMap::default(), Duration::ZERO));
        assert!(s.contains("LINK LOST"), "{s}");
        assert!(s.contains("no telemetry for 1.5 s"), "{s}");
        // The station clock stopped with the link (direct mode, a dead bench): the wall
        // clock tells.
        let s = text(&draw(
            &frontal(),
            &KeyMap::default(),
            Duration::from_secs(3),
        ));
        assert!(s.contains("LINK LOST"), "{s}");
        assert!(s.contains("nothing received for 3.0 s"), "{s}");
        assert!(s.contains("LINK LOST (no data)"), "{s}");
        let s = text(&draw(
            &ConsoleModel::new(SETTINGS),
            &KeyMap::default(),
            Duration::from_secs(3),
        ));
        assert!(s.contains("NO TELEMETRY YET"), "{s}");
        assert!(!s.contains("LINK LOST"), "{s}");
    }

    #[test]
    fn kill_and_help_prompts_show() {
        let mut keys = KeyMap::default();
        keys.on_key(KeyEvent::from(KeyCode::Char('k')));
        let s = text(&draw(&frontal(), &keys, Duration::ZERO));
        assert!(s.contains("confirm kill"), "{s}");
        assert!(s.contains("y: kill now"), "{s}");
        keys.on_key(KeyEvent::from(KeyCode::Char('n')));
        let s = text(&draw(&frontal(), &keys, Duration::ZERO));
        assert!(!s.contains("confirm kill"), "{s}");
        assert!(s.contains("kill cancelled"), "{s}");
        keys.on_key(KeyEvent::from(KeyCode::Char('?')));
        let s = text(&draw(&frontal(), &keys, Duration::ZERO));
        assert!(s.contains("keys (? or Esc closes)"), "{s}");
        assert!(s.contains("take off 1.0 m"), "{s}");
    }

    #[test]
    fn an_empty_model_and_a_tiny_terminal_draw() {
        let s = text(&draw(
            &ConsoleModel::new(SETTINGS),
            &KeyMap::default(),
            Duration::ZERO,
        ));
        assert!(s.contains("no telemetry yet"), "{s}");
        assert!(s.contains("waiting for the station clock"), "{s}");
        let mut terminal = Terminal::new(TestBackend::new(20, 5)).unwrap();
        let mut keys = KeyMap::default();
        keys.on_key(KeyEvent::from(KeyCode::Char('k')));
        terminal
            .draw(|f| render(f, &frontal(), &keys, Duration::ZERO))
            .unwrap();
    }
}
