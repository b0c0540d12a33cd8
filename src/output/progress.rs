//! Progress of a run: a bar on a terminal (indicatif, with the `cli` feature), one plain line
//! per output otherwise.

/// The progress bar on a terminal: one line of at most 80 columns, moved every step,
/// `[bar] 42% t = 8.400 τ  0:00:12 ETA 0:00:16`.
pub const PROGRESS_TEMPLATE: &str = "{bar:32} {percent:>3}% t = {msg:>8} τ  {elapsed_precise} ETA {eta_precise}";

#[cfg(feature = "cli")]
pub(super) type Bar = indicatif::ProgressBar;

/// Without the `cli` feature there is no bar: progress goes out as plain lines.
#[cfg(not(feature = "cli"))]
pub(super) struct Bar;

#[cfg(not(feature = "cli"))]
impl Bar {
    pub(super) fn set_position(&self, _: u64) {}
    pub(super) fn set_message(&self, _: String) {}
    pub(super) fn finish_and_clear(&self) {}
}

#[cfg(not(feature = "cli"))]
pub(super) fn progress_bar(_progress: Option<bool>, _steps: u64) -> Option<Bar> {
    None
}

#[cfg(feature = "cli")]
pub(super) fn progress_bar(progress: Option<bool>, steps: u64) -> Option<Bar> {
    match progress {
        Some(true) => {
            let b = indicatif::ProgressBar::new(steps);
            b.set_style(indicatif::ProgressStyle::with_template(PROGRESS_TEMPLATE).expect("static template"));
            b.set_message("0.000");
            Some(b)
        }
        _ => None,
    }
}

/// Off a terminal, one plain line per output.
pub(super) fn report_progress(bar: &Option<Bar>, progress: Option<bool>, k: u64, n: u64, t: f64, wall: f64) {
    match (bar, progress) {
        (Some(_), _) => {}
        (None, Some(_)) => {
            let eta = wall / k as f64 * (n - k) as f64;
            eprintln!("output {k}/{n}  t = {t:.4}  elapsed {wall:.1} s  ETA {eta:.1} s");
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    /// The terminal bar fits 80 columns at its widest (hours of elapsed time and ETA, t ≥ 1000).
    #[test]
    fn progress_line_fits_80_columns() {
        let line = super::PROGRESS_TEMPLATE
            .replace("{bar:32}", &"#".repeat(32))
            .replace("{percent:>3}", "100")
            .replace("{msg:>8}", "1000.000")
            .replace("{elapsed_precise}", "99:59:59")
            .replace("{eta_precise}", "99:59:59");
        assert!(!line.contains('{'), "every placeholder replaced: {line}");
        assert!(line.chars().count() <= 80, "{} columns: {line}", line.chars().count());
    }
}
