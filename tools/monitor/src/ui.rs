//! The terminal view (ratatui): a header of the run's numbers, force against
//! set-point and the tracking errors as charts over the window, lateness per
//! second as a table, and a status line. Also the lister's table of live runs.
//! The words come from `text.rs`; this only lays them out.

use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, Borders, Cell, Chart, Dataset, GraphType, Paragraph, Row, Table, TableState,
};
use ratatui::Frame;
use shared::feed::FeedStatus;

use crate::series::Window;
use crate::text::{num, run_cells, RunRow, Screen, RUN_HEADS};

/// Draws one frame of the run view.
pub fn draw(f: &mut Frame, s: &Screen) {
    let [head, body, foot] = Layout::vertical([
        Constraint::Length(7),
        Constraint::Min(8),
        Constraint::Length(1),
    ])
    .areas(f.area());
    let header: Vec<Line> = s.header().into_iter().map(Line::from).collect();
    let title = format!(" fnnpid monitor: {} ", s.prefix);
    f.render_widget(
        Paragraph::new(header).block(Block::default().borders(Borders::ALL).title(title)),
        head,
    );

    let [left, right] =
        Layout::horizontal([Constraint::Percentage(68), Constraint::Percentage(32)]).areas(body);
    let [top, bottom] =
        Layout::vertical([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(left);
    let v = s.view;
    let charts = [
        (
            top,
            s.force_title(),
            [
                (&v.force, "f_n", Color::Cyan),
                (&v.set_point, "f_ref", Color::Yellow),
            ],
            "N",
        ),
        (
            bottom,
            s.errors_title(),
            [
                (&v.err_t, "e_t", Color::Green),
                (&v.err_n, "e_n", Color::Magenta),
            ],
            "µm",
        ),
    ];
    for (area, title, series, unit) in charts {
        chart(f, area, &title, series, unit);
    }
    lateness(f, right, s);

    let (style, help) = match s.status {
        FeedStatus::Live if s.error.is_none() => (Style::default(), "q quit"),
        FeedStatus::Ended => (
            Style::default()
                .fg(Color::Black)
                .bg(Color::Yellow)
                .add_modifier(Modifier::BOLD),
            "q quit",
        ),
        _ => (Style::default().fg(Color::Yellow), "q quit"),
    };
    let line = Line::from(vec![
        Span::styled(format!(" {} ", s.status_line().to_uppercase_first()), style),
        Span::raw(format!("   {help}")),
    ]);
    f.render_widget(Paragraph::new(line), foot);
}

trait UpperFirst {
    fn to_uppercase_first(&self) -> String;
}

impl UpperFirst for String {
    fn to_uppercase_first(&self) -> String {
        let mut c = self.chars();
        c.next()
            .map(|h| h.to_uppercase().chain(c).collect())
            .unwrap_or_default()
    }
}

fn chart(f: &mut Frame, area: Rect, title: &str, series: [(&Window, &str, Color); 2], unit: &str) {
    let width = usize::from(area.width.max(10)) * 2;
    let points: Vec<Vec<(f64, f64)>> = series.iter().map(|(w, _, _)| w.sampled(width)).collect();
    let x = series[0].0.bounds();
    let y = series
        .iter()
        .filter_map(|(w, _, _)| w.range())
        .reduce(|a, b| [a[0].min(b[0]), a[1].max(b[1])])
        .map(|[lo, hi]| {
            let pad = ((hi - lo) * 0.1).max(1e-3);
            [lo - pad, hi + pad]
        })
        .unwrap_or([-1.0, 1.0]);
    let datasets = series
        .iter()
        .zip(&points)
        .map(|((_, name, color), p)| {
            Dataset::default()
                .name(*name)
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::default().fg(*color))
                .data(p)
        })
        .collect();
    let labels = |[a, b]: [f64; 2]| vec![num(a), num((a + b) / 2.0), num(b)];
    let c = Chart::new(datasets)
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(format!(" {title} ")),
        )
        .x_axis(Axis::default().title("t (s)").bounds(x).labels(labels(x)))
        .y_axis(Axis::default().title(unit).bounds(y).labels(labels(y)));
    f.render_widget(c, area);
}

fn lateness(f: &mut Frame, area: Rect, s: &Screen) {
    let (head, rows) = s.lateness_rows();
    let widths = [
        Constraint::Length(6),
        Constraint::Length(6),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(8),
    ];
    let t = Table::new(rows.into_iter().map(Row::new), widths)
        .header(
            Row::new(head.into_iter().map(Cell::from))
                .style(Style::default().add_modifier(Modifier::BOLD)),
        )
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(" lateness per second of run time "),
        );
    f.render_widget(t, area);
}

/// Draws the lister: the live runs, the selected one highlighted.
pub fn draw_runs(f: &mut Frame, rows: &[RunRow], selected: usize, note: &str) {
    let [body, foot] =
        Layout::vertical([Constraint::Min(3), Constraint::Length(1)]).areas(f.area());
    let widths = [
        Constraint::Length(3),
        Constraint::Min(20),
        Constraint::Length(10),
        Constraint::Length(12),
        Constraint::Length(8),
    ];
    let table_rows = run_cells(rows).into_iter().map(Row::new);
    let t = Table::new(table_rows, widths)
        .header(Row::new(RUN_HEADS).style(Style::default().add_modifier(Modifier::BOLD)))
        .row_highlight_style(Style::default().add_modifier(Modifier::REVERSED))
        .highlight_symbol("> ")
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(" fnnpid monitor: live runs on this machine "),
        );
    let mut state = TableState::default().with_selected((!rows.is_empty()).then_some(selected));
    f.render_stateful_widget(t, body, &mut state);
    f.render_widget(Paragraph::new(format!(" {note}")), foot);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procs::RunInfo;
    use crate::text::tests::screen;
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    fn text_of(t: &Terminal<TestBackend>) -> String {
        let b = t.backend().buffer();
        let mut out = String::new();
        for y in 0..b.area.height {
            for x in 0..b.area.width {
                out.push_str(b[(x, y)].symbol());
            }
            out.push('\n');
        }
        out
    }

    #[test]
    fn the_run_view_draws_in_a_small_terminal_without_a_tty() {
        let v = crate::model::fixture(300, 5.0);
        let info = RunInfo::default();
        let s = screen("p-1", FeedStatus::Ended, &v, &info);
        for (w, h) in [(120, 40), (60, 16), (20, 5)] {
            let mut t = Terminal::new(TestBackend::new(w, h)).expect("terminal");
            t.draw(|f| draw(f, &s)).expect("draw");
            if w == 120 {
                let text = text_of(&t);
                for want in [
                    "fnnpid monitor: p-1",
                    "tick 299",
                    "force f_n 5.000 N",
                    "Run ended (completed) at tick 299",
                ] {
                    assert!(text.contains(want), "`{want}` missing:\n{text}");
                }
            }
        }
        let mut t = Terminal::new(TestBackend::new(80, 10)).expect("terminal");
        let rows = [RunRow {
            prefix: "fnnpid-9".to_string(),
            mode: None,
            tick: Some(5),
            misses: Some(0),
        }];
        t.draw(|f| draw_runs(f, &rows, 0, "enter: open"))
            .expect("draw");
        assert!(text_of(&t).contains("> 1"), "{}", text_of(&t));
    }
}
