//! Progress of long client work (a folder of frames): one line that redraws itself
//! on a terminal, and a line every ten items when stderr is a file.

use std::io::Write;
use std::time::Instant;

/// One line that redraws itself: `[#####.....] 12/40  3.1/s  eta 9 s`.
pub struct Progress {
    total: usize,
    done: usize,
    start: Instant,
    enabled: bool,
}

impl Progress {
    pub fn new(total: usize) -> Self {
        use std::io::IsTerminal;
        Self {
            total,
            done: 0,
            start: Instant::now(),
            enabled: std::io::stderr().is_terminal(),
        }
    }

    pub fn step(&mut self, label: &str) {
        self.done += 1;
        let rate = self.done as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        let left = (self.total - self.done) as f64 / rate.max(1e-9);
        let filled = (30 * self.done) / self.total.max(1);
        let bar = format!("{}{}", "#".repeat(filled), ".".repeat(30 - filled));
        let line = format!(
            "[{bar}] {}/{}  {rate:.1}/s  eta {left:.0} s  {label}",
            self.done, self.total
        );
        if self.enabled {
            eprint!("\r\x1b[2K{line}");
            if self.done == self.total {
                eprintln!();
            }
        } else if self.done == self.total || self.done.is_multiple_of(10) {
            eprintln!("{line}");
        }
        let _ = std::io::stderr().flush();
    }
}
