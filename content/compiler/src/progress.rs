//! Progress for the long steps of a build: a spinner or a bar on a
//! terminal, log lines elsewhere.

/// Progress for long steps: a spinner on a terminal, log lines elsewhere.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    pub fn new(show: bool) -> Progress {
        let bar = show.then(|| {
            let b = indicatif::ProgressBar::new_spinner();
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
                    .expect("static template"),
            );
            b.enable_steady_tick(std::time::Duration::from_millis(120));
            b
        });
        Progress { bar }
    }

    pub fn hidden() -> Progress {
        Progress { bar: None }
    }

    pub fn step(&self, msg: &str) {
        tracing::debug!("{msg}");
        if let Some(b) = &self.bar {
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
                    .expect("static template"),
            );
            b.set_length(0);
            b.set_message(msg.to_owned());
        }
    }

    /// A step that counts up to `total` (samples bound, say).
    pub fn counted(&self, msg: &str, total: u64) {
        tracing::debug!("{msg}");
        if let Some(b) = &self.bar {
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {msg} [{bar:30}] {pos}/{len} ({eta} left)",
                )
                .expect("static template")
                .progress_chars("=> "),
            );
            b.set_length(total);
            b.set_position(0);
            b.set_message(msg.to_owned());
        }
    }

    pub fn advance(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc(n);
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
