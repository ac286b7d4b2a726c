//! Progress of a long run on stderr (`rota-sim run`, `rota-sim serve`): a progress bar when
//! stderr is a terminal; when it is a pipe or a file, an occasional plain line, so logs get no
//! carriage returns and no redraws.

use std::io::IsTerminal as _;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Wall time between two plain progress lines when stderr is not a terminal.
pub const LINE_EVERY: Duration = Duration::from_secs(10);

/// A progress display on stderr.
#[derive(Debug)]
pub struct Progress {
    inner: Inner,
}

#[derive(Debug)]
enum Inner {
    Bar(ProgressBar),
    Lines { last: Instant },
}

impl Progress {
    /// A display for a run of at most `total_s` simulated seconds (a bar up to it), or of no
    /// known length (`None`: a spinner). Chooses a bar when stderr is a terminal, lines else.
    pub fn stderr(total_s: Option<f64>) -> Self {
        if std::io::stderr().is_terminal() {
            Self::bar(total_s)
        } else {
            Self::lines()
        }
    }

    /// Plain lines every [`LINE_EVERY`], whatever stderr is.
    pub fn lines() -> Self {
        Progress {
            inner: Inner::Lines {
                last: Instant::now(),
            },
        }
    }

    fn bar(total_s: Option<f64>) -> Self {
        let bar = match total_s {
            // Whole seconds are fine enough for a bar; the cap keeps the cast in range.
            Some(t) => {
                let bar = ProgressBar::with_draw_target(
                    Some(t.clamp(1.0, 1e12).ceil() as u64),
                    ProgressDrawTarget::stderr(),
                );
                bar.set_style(
                    ProgressStyle::with_template(
                        "{spinner} sim {pos:>6}/{len} s [{bar:30}] {elapsed} {msg}",
                    )
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
                );
                bar
            }
            None => {
                let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
                bar.set_style(
                    ProgressStyle::with_template("{spinner} {elapsed} {msg}")
                        .unwrap_or_else(|_| ProgressStyle::default_spinner()),
                );
                bar
            }
        };
        Progress {
            inner: Inner::Bar(bar),
        }
    }

    /// Reports `position_s` seconds done (simulated for `run`, served for `serve`) and what is
    /// going on. Cheap enough to call every half second; lines are only written every
    /// [`LINE_EVERY`].
    pub fn update(&mut self, position_s: f64, message: &str) {
        match &mut self.inner {
            Inner::Bar(bar) => {
                bar.set_position(position_s.max(0.0) as u64);
                bar.set_message(message.to_string());
            }
            Inner::Lines { last } => {
                if last.elapsed() >= LINE_EVERY {
                    *last = Instant::now();
                    eprintln!("  {position_s:.1} s  {message}");
                }
            }
        }
    }

    /// Ends the display: the bar is cleared (the summary follows on stdout).
    pub fn finish(self) {
        if let Inner::Bar(bar) = self.inner {
            bar.finish_and_clear();
        }
    }
}
