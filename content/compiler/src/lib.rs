//! The Lianpu content compiler: face rig and exhibit sources in, signed
//! content pack out. `main.rs` is only the command line over this library.

pub mod binding;
pub mod build;
pub mod character;
pub mod clips;
pub mod error;
pub mod fap;
pub mod hierarchy;
pub mod inspect;
pub mod packing;
pub mod paint;
pub mod preview;
pub mod regions;
pub mod rig;
pub mod samples;
pub mod signing;
pub mod sources;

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
            b.set_message(msg.to_owned());
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
