//! The run report's plots, drawn with plotters as SVG text (no fonts needed: the SVG names
//! its font and the viewer lays the text out).

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use protocol::link::gcs_to_vehicle::NavState;

use super::series::{
    Alarm, AlarmSpan, CanSeries, Curve, EtaSeries, FlowSeries, LinkSeries, MapView, STATE_ROWS,
    StateSpan, from_zero, robust_range, state_row, state_steps, within,
};

/// What drawing a plot can fail with.
pub type PlotError = DrawingAreaErrorKind<std::io::Error>;

/// The width of every plot, px.
const WIDTH_PX: u32 = 1000;
/// The outer margin of a panel, px.
const MARGIN_PX: u32 = 15;
/// The room for the x axis's labels, px.
const X_LABELS_PX: u32 = 50;
/// The room for the y axis's labels, px.
const Y_LABELS_PX: u32 = 70;
/// The room for a panel's title, px (about what plotters gives a 20 px caption).
const TITLE_PX: u32 = 30;
/// The heights of the trajectory's top and side views, px.
const MAP_HEIGHTS_PX: (u32, u32) = (560, 340);

/// The width-to-height ratio of a map view's plot area `height_px` high.
const fn map_aspect(height_px: u32) -> f64 {
    (WIDTH_PX - 2 * MARGIN_PX - Y_LABELS_PX) as f64
        / (height_px - 2 * MARGIN_PX - X_LABELS_PX - TITLE_PX) as f64
}

/// The top view's plot area, width over height (for equal scales; the side view shares its
/// x axis).
pub const TOP_VIEW_ASPECT: f64 = map_aspect(MAP_HEIGHTS_PX.0);

const DOWNLINK: RGBColor = RGBColor(31, 119, 180);
const UPLINK: RGBColor = RGBColor(214, 39, 40);
const MEASURED: RGBColor = RGBColor(31, 119, 180);
const REFERENCE: RGBColor = RGBColor(0, 0, 0);
const TRUTH: RGBColor = RGBColor(255, 127, 14);
const THRESHOLD: RGBColor = RGBColor(214, 39, 40);
const OBSTACLE: RGBColor = RGBColor(120, 120, 120);
const ALARM: RGBColor = RGBColor(214, 39, 40);

/// The colour of a navigation state (`None`: before the first guidance).
fn state_color(state: Option<NavState>) -> RGBColor {
    match state {
        None => RGBColor(190, 190, 190),
        Some(NavState::Hover) => RGBColor(127, 127, 127),
        Some(NavState::Frontal) => RGBColor(31, 119, 180),
        Some(NavState::Lateral) => RGBColor(255, 127, 14),
        Some(NavState::Altitude) => RGBColor(44, 160, 44),
        Some(NavState::DeadEnd) => RGBColor(214, 39, 40),
    }
}

/// The legend's name of a navigation state.
fn state_label(state: Option<NavState>) -> String {
    state.map_or_else(|| "before guidance".into(), |s| format!("{s:?}"))
}

/// A plot of `size` px drawn by `draw` on a white page, as SVG text.
fn svg(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    Ok(text)
}

/// A chart of plain axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart with a title and both axes' label areas.
fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABELS_PX)
        .y_label_area_size(Y_LABELS_PX)
        .build_cartesian_2d(x, y)
}

/// How a curve is drawn.
#[derive(Debug, Clone, Copy)]
enum Stroke {
    Solid,
    Dashed,
    Dots,
    /// A bar from 0 to each value, from its time + `offset_s` for `width_s`.
    Bars {
        offset_s: f64,
        width_s: f64,
    },
}

/// A curve of a time plot.
struct Line<'a> {
    label: &'a str,
    color: RGBColor,
    stroke: Stroke,
    points: &'a [(f64, f64)],
}

/// A time plot of `lines` (the empty ones left out) over `time`, with a legend.
fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    time: Range<f64>,
    y: Range<f64>,
    lines: &[Line<'_>],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let end_s = time.end;
    let mut chart = chart(area, title, time, y.clone())?;
    chart
        .configure_mesh()
        .x_desc("simulation time (s)")
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()?;
    // Nothing is drawn beyond the axes (plotters would draw it over the margins).
    for line in lines.iter().filter(|l| !l.points.is_empty()) {
        let color = line.color;
        let style = color.stroke_width(2);
        let runs = || within(line.points, &y).into_iter();
        let drawn = match line.stroke {
            Stroke::Solid => chart.draw_series(runs().map(|run| PathElement::new(run, style)))?,
            Stroke::Dashed => {
                chart.draw_series(runs().map(|run| DashedPathElement::new(run, 8, 5, style)))?
            }
            Stroke::Dots => {
                chart.draw_series(runs().flatten().map(|p| Circle::new(p, 2, color.filled())))?
            }
            Stroke::Bars { offset_s, width_s } => {
                chart.draw_series(line.points.iter().map(|&(t, v)| {
                    // Within the time axis: the run may end inside the bar's second.
                    let (from_s, to_s) = (t + offset_s, t + offset_s + width_s);
                    Rectangle::new(
                        [(from_s.min(end_s), 0.0), (to_s.min(end_s), v.min(y.end))],
                        color.mix(0.8).filled(),
                    )
                }))?
            }
        };
        drawn.label(line.label);
        match line.stroke {
            Stroke::Dots => drawn.legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled())),
            Stroke::Bars { .. } => drawn.legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], color.mix(0.8).filled())
            }),
            Stroke::Solid | Stroke::Dashed => drawn.legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            }),
        };
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.6))
        .border_style(BLACK)
        .draw()
}

/// The values of `curves`.
fn values<'a>(curves: &'a [&'a Curve]) -> impl Iterator<Item = f64> + 'a {
    curves.iter().flat_map(|c| c.iter().map(|p| p.1))
}

/// The values of `curves` and 0.
fn with_zero<'a>(curves: &'a [&'a Curve]) -> impl Iterator<Item = f64> + 'a {
    values(curves).chain([0.0])
}

/// Axis ticks with at most three decimals and no `-0` (the sweeps' plots use it too).
pub(crate) fn tick(v: &f64) -> String {
    let text = format!("{v:.3}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".into()
    } else {
        text.into()
    }
}

/// `trajectory.svg`: the top view (x–y) and the side view (x–altitude) of the true
/// trajectory, coloured by navigation state, with the boxes; the legend on the top view.
pub fn trajectory_svg(top: &MapView, side: &MapView) -> Result<String, PlotError> {
    svg((WIDTH_PX, MAP_HEIGHTS_PX.0 + MAP_HEIGHTS_PX.1), |root| {
        let (upper, lower) = root.split_vertically(MAP_HEIGHTS_PX.0);
        map_panel(
            &upper,
            "True trajectory from above",
            "y, right (m)",
            top,
            &|v: &f64| tick(&-v),
            true,
        )?;
        map_panel(
            &lower,
            "True trajectory from the side",
            "altitude (m)",
            side,
            &tick,
            false,
        )
    })
}

/// One map view: the boxes, the trajectory by state, its start and end; the legend if
/// `legend`.
fn map_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    view: &MapView,
    y_labels: &dyn Fn(&f64) -> String,
    legend: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = chart(area, title, view.bounds.x.clone(), view.bounds.y.clone())?;
    chart
        .configure_mesh()
        .x_desc("x, forward (m)")
        .x_label_formatter(&tick)
        .y_desc(y_desc)
        .y_label_formatter(y_labels)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()?;
    let boxes = chart.draw_series(view.boxes.iter().map(|b| {
        Rectangle::new(
            [(b.x.start, b.y.start), (b.x.end, b.y.end)],
            OBSTACLE.mix(0.4).filled(),
        )
    }))?;
    if !view.boxes.is_empty() {
        boxes.label("obstacle").legend(|(x, y)| {
            Rectangle::new([(x, y - 5), (x + 20, y + 5)], OBSTACLE.mix(0.4).filled())
        });
    }
    let mut labelled = Vec::new();
    for (state, curve) in &view.pieces {
        let color = state_color(*state);
        let drawn = chart.draw_series(LineSeries::new(
            curve.iter().copied(),
            color.stroke_width(2),
        ))?;
        if !labelled.contains(state) {
            labelled.push(*state);
            drawn.label(state_label(*state)).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
        }
    }
    chart
        .draw_series([Circle::new(view.start, 6, GREEN.filled())])?
        .label("start")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, GREEN.filled()));
    chart
        .draw_series([TriangleMarker::new(view.end, 7, BLACK.filled())])?
        .label("end")
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 5, BLACK.filled()));
    if !legend {
        return Ok(());
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.6))
        .border_style(BLACK)
        .draw()
}

/// `flow.svg`, as Fig. 5: `cam_d`'s forward flow, measured, its set point and the truth;
/// the lateral flow below.
pub fn flow_svg(flow: &FlowSeries, time: Range<f64>) -> Result<String, PlotError> {
    svg((WIDTH_PX, 800), |root| {
        let panels = root.split_evenly((2, 1));
        let names = [
            (
                "Forward flow of cam_d (Fig. 5)",
                "forward flow Ṽ_OFx (px/s)",
                "x",
            ),
            ("Lateral flow of cam_d", "lateral flow Ṽ_OFy (px/s)", "y"),
        ];
        for (k, (area, (title, y_desc, axis))) in panels.iter().zip(names).enumerate() {
            // The set point always in view; brief excursions of the flows (taking off,
            // landing) cut.
            let y = robust_range(
                values(&[&flow.measured_px_s[k], &flow.truth_px_s[k]]),
                with_zero(&[&flow.reference_px_s[k]]),
            );
            let measured = format!("measured Ṽ_OF{axis} (guidance)");
            let reference = format!("set point V̄_OF{axis} ref (eq. 40)");
            let truth = format!("true −f·V_{}/Z", axis.to_uppercase());
            time_panel(
                area,
                title,
                y_desc,
                time.clone(),
                y,
                &[
                    Line {
                        label: &truth,
                        color: TRUTH,
                        stroke: Stroke::Solid,
                        points: &flow.truth_px_s[k],
                    },
                    Line {
                        label: &measured,
                        color: MEASURED,
                        stroke: Stroke::Solid,
                        points: &flow.measured_px_s[k],
                    },
                    Line {
                        label: &reference,
                        color: REFERENCE,
                        stroke: Stroke::Dashed,
                        points: &flow.reference_px_s[k],
                    },
                ],
            )?;
        }
        Ok(())
    })
}

/// `eta.svg`, as Fig. 6: η measured by `cam_f` and true, with the threshold ε_obs of S_o.
pub fn eta_svg(eta: &EtaSeries, time: Range<f64>) -> Result<String, PlotError> {
    svg((WIDTH_PX, 500), |root| {
        // ε_obs always in view; brief excursions of η (taking off, landing) cut.
        let y = robust_range(
            values(&[&eta.measured_per_s, &eta.truth_per_s]),
            with_zero(&[&eta.threshold_per_s]),
        );
        time_panel(
            root,
            "Inverse time-to-contact η of cam_f (Fig. 6)",
            "η (1/s)",
            time,
            y,
            &[
                Line {
                    label: "true η = V_X / depth ahead",
                    color: TRUTH,
                    stroke: Stroke::Solid,
                    points: &eta.truth_per_s,
                },
                Line {
                    label: "measured η (guidance)",
                    color: MEASURED,
                    stroke: Stroke::Solid,
                    points: &eta.measured_per_s,
                },
                Line {
                    label: "ε_obs, threshold of S_o (eq. 20)",
                    color: THRESHOLD,
                    stroke: Stroke::Dashed,
                    points: &eta.threshold_per_s,
                },
            ],
        )
    })
}

/// `states.svg`: the navigation state (Fig. 3) over time, and the alarms' spans below.
pub fn states_svg(
    spans: &[StateSpan],
    alarms: &[AlarmSpan],
    time: Range<f64>,
) -> Result<String, PlotError> {
    svg((WIDTH_PX, 600), |root| {
        let (upper, lower) = root.split_vertically(340);
        let names: Vec<String> = STATE_ROWS.iter().map(|&s| state_label(Some(s))).collect();
        let mut chart = rows_chart(
            &upper,
            "Navigation state (Fig. 3)",
            "state",
            time.clone(),
            &names,
        )?;
        chart.draw_series(spans.iter().map(|s| {
            let row = state_row(s.state) as f64;
            Rectangle::new(
                [(s.start_s, row - 0.3), (s.end_s, row + 0.3)],
                state_color(Some(s.state)).filled(),
            )
        }))?;
        chart.draw_series(LineSeries::new(state_steps(spans), BLACK.stroke_width(1)))?;
        let names: Vec<String> = Alarm::ALL.iter().map(|a| a.label().to_owned()).collect();
        let mut chart = rows_chart(
            &lower,
            "Alarms raised (eq. 20, 23–26)",
            "alarm",
            time,
            &names,
        )?;
        chart.draw_series(alarms.iter().map(|s| {
            let y = s.alarm.row() as f64;
            Rectangle::new(
                [(s.start_s, y - 0.25), (s.end_s, y + 0.25)],
                ALARM.mix(0.5).filled(),
            )
        }))?;
        chart.draw_series(alarms.iter().map(|s| {
            let y = s.alarm.row() as f64;
            PathElement::new(
                vec![(s.start_s, y - 0.4), (s.start_s, y + 0.4)],
                ALARM.stroke_width(2),
            )
        }))?;
        Ok(())
    })
}

/// A chart of named rows (bottom to top) against time.
fn rows_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    time: Range<f64>,
    names: &[String],
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = chart(area, title, time, -0.5..names.len() as f64 - 0.5)?;
    // The labels at whole numbers only: one more label than rows makes plotters step by 1.
    let label = |v: &f64| {
        let k = v.round();
        if (v - k).abs() < 1e-6 && k >= 0.0 {
            names.get(k as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .x_desc("simulation time (s)")
        .y_desc(y_desc)
        .y_labels(names.len() + 1)
        .y_label_formatter(&label)
        .disable_y_mesh()
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()?;
    Ok(chart)
}

/// `link.svg`: the applied latency of each delivered message against its send time, per
/// direction, and the share of messages lost in each second.
pub fn link_svg(link: &LinkSeries, time: Range<f64>) -> Result<String, PlotError> {
    svg((WIDTH_PX, 800), |root| {
        let (upper, lower) = root.split_vertically(450);
        time_panel(
            &upper,
            "Applied link latency of each delivered message",
            "latency (ms)",
            time.clone(),
            from_zero(values(&[&link.latency_ms[0], &link.latency_ms[1]])),
            &[
                Line {
                    label: "downlink (vehicle → ground station)",
                    color: DOWNLINK,
                    stroke: Stroke::Dots,
                    points: &link.latency_ms[0],
                },
                Line {
                    label: "uplink (ground station → vehicle)",
                    color: UPLINK,
                    stroke: Stroke::Dots,
                    points: &link.latency_ms[1],
                },
            ],
        )?;
        time_panel(
            &lower,
            "Messages lost in each second of send time",
            "lost (% of sent)",
            time,
            from_zero(values(&[&link.loss_pct[0], &link.loss_pct[1]])),
            &[
                Line {
                    label: "downlink",
                    color: DOWNLINK,
                    stroke: Stroke::Bars {
                        offset_s: 0.05,
                        width_s: 0.45,
                    },
                    points: &link.loss_pct[0],
                },
                Line {
                    label: "uplink",
                    color: UPLINK,
                    stroke: Stroke::Bars {
                        offset_s: 0.5,
                        width_s: 0.45,
                    },
                    points: &link.loss_pct[1],
                },
            ],
        )
    })
}

/// `can.svg`: the simulated CAN bus's load each second, in all and of the IMU with its
/// commands, against the bus's capacity.
pub fn can_svg(can: &CanSeries, time: Range<f64>) -> Result<String, PlotError> {
    svg((WIDTH_PX, 450), |root| {
        let full: Curve = vec![(time.start, 100.0), (time.end, 100.0)];
        time_panel(
            root,
            "CAN bus load, each second of simulation time",
            "load (% of the bitrate)",
            time.clone(),
            from_zero(values(&[&can.total_pct, &full])),
            &[
                Line {
                    label: "all frames",
                    color: MEASURED,
                    stroke: Stroke::Solid,
                    points: &can.total_pct,
                },
                Line {
                    label: "RawIMU and the esc.RawCommand answering it",
                    color: TRUTH,
                    stroke: Stroke::Solid,
                    points: &can.control_pct,
                },
                Line {
                    label: "capacity of the bus",
                    color: THRESHOLD,
                    stroke: Stroke::Dashed,
                    points: &full,
                },
            ],
        )
    })
}
