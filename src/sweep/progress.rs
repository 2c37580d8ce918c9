//! Progress of a sweep on stderr: runs done of all, runs per second and the time left. On a
//! terminal a bar (indicatif); otherwise (a Slurm or Kubernetes log) a plain line at every
//! tenth of the runs and at least once a minute.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Progress of one sweep.
pub struct Progress {
    bar: Option<ProgressBar>,
    plain: Option<Mutex<Plain>>,
}

struct Plain {
    name: String,
    total: u64,
    done: u64,
    start_done: u64,
    started: Instant,
    last: Instant,
    last_tenth: u64,
}

impl Plain {
    fn line(&self) -> String {
        let ran = self.done - self.start_done;
        let dt = self.started.elapsed().as_secs_f64();
        let rate = if dt > 0.0 { ran as f64 / dt } else { 0.0 };
        let left = self.total - self.done;
        let eta = if rate > 0.0 {
            format!("{:.0} s", left as f64 / rate)
        } else {
            "?".into()
        };
        format!(
            "sweep {}: {}/{} runs, {rate:.2} runs/s, ETA {eta}",
            self.name, self.done, self.total
        )
    }
}

impl Progress {
    /// Progress of `total` runs, `done` of them before this invocation; nothing when `show`
    /// is false.
    pub fn new(name: &str, total: u64, done: u64, show: bool) -> Progress {
        if !show {
            return Progress {
                bar: None,
                plain: None,
            };
        }
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template(
                    "{msg} [{bar:30}] {pos}/{len} runs, {per_sec}, {elapsed} (ETA {eta})",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.set_message(format!("sweep {name}"));
            bar.set_position(done);
            bar.reset_eta();
            return Progress {
                bar: Some(bar),
                plain: None,
            };
        }
        let now = Instant::now();
        let p = Plain {
            name: name.into(),
            total,
            done,
            start_done: done,
            started: now,
            last: now,
            last_tenth: done * 10 / total.max(1),
        };
        eprintln!("{}", p.line());
        Progress {
            bar: None,
            plain: Some(Mutex::new(p)),
        }
    }

    /// One more run done.
    pub fn inc(&self) {
        if let Some(b) = &self.bar {
            b.inc(1);
        }
        if let Some(p) = &self.plain {
            if let Ok(mut p) = p.lock() {
                p.done += 1;
                let tenth = p.done * 10 / p.total.max(1);
                if tenth > p.last_tenth || p.last.elapsed() >= Duration::from_secs(60) {
                    p.last_tenth = tenth;
                    p.last = Instant::now();
                    eprintln!("{}", p.line());
                }
            }
        }
    }

    /// The end.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
