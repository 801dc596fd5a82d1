//! `lianpu-player`: the kiosk player. `render` and `contact-sheet` draw
//! through the same GPU pipeline as the kiosk, into PNGs.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use std::sync::Arc;

use lianpu_kiosk::KioskConfig;
use lianpu_player::bench;
use lianpu_player::exhibit::{self, Exhibit, Packs};
use lianpu_player::installed::{self, Overrides, PackSettings};
use lianpu_player::library::{Character, LoadedPack};
use lianpu_player::offscreen::{self, Shot};
use lianpu_player::show::ShowOptions;
use lianpu_render::{Face, Gpu, Lighting, Renderer, Shape, Target, OFFSCREEN_FORMAT};

#[derive(Parser)]
#[command(name = "lianpu-player", version, about = "The Lianpu kiosk player")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args)]
struct PackArgs {
    #[arg(long)]
    pack: PathBuf,
    /// minisign public key: refuse a pack it did not sign.
    #[arg(long)]
    key: Option<PathBuf>,
}

impl PackArgs {
    fn open(&self) -> Result<LoadedPack> {
        let key = match &self.key {
            Some(k) => Some(lianpu_player::library::read_small_text(
                k,
                lianpu_format::pack::MAX_PUBLIC_KEY_BYTES,
            )?),
            None => None,
        };
        Ok(LoadedPack::open(&self.pack, key.as_deref())?)
    }
}

const DEFAULT_CONFIG: &str = "/etc/lianpu/kiosk.toml";

/// Where the library is and whom packs must come from, in place of the
/// config's `[packs]`.
#[derive(clap::Args)]
struct LibraryArgs {
    /// The pack library directory.
    #[arg(long)]
    library: Option<PathBuf>,
    /// A trusted public key file, in place of the config's keys (repeatable).
    #[arg(long = "trust")]
    trust: Vec<PathBuf>,
    /// Also trust the demo key. Its secret half is in the repository, so
    /// anyone can sign for it: for trying the player, never in a museum.
    #[arg(long)]
    demo: bool,
}

impl LibraryArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            library: self.library.clone(),
            trust: self.trust.clone(),
            demo: self.demo,
        }
    }

    /// The settings from `config` (strictly: a technician's command stops
    /// on a broken config or an unreadable key) or, where that file is
    /// absent, the defaults.
    fn settings(&self, config: &std::path::Path) -> Result<PackSettings> {
        let packs = if config.exists() {
            exhibit::load_config(config)
                .map_err(anyhow::Error::msg)?
                .packs
        } else {
            lianpu_kiosk::Packs::default()
        };
        let s = self.overrides().settings(&packs);
        if !s.problems.is_empty() {
            bail!("{}", s.problems.join("; "));
        }
        Ok(s)
    }
}

#[derive(Subcommand)]
enum Command {
    /// Draw one character into a PNG through the GPU pipeline.
    Render {
        #[command(flatten)]
        pack: PackArgs,
        #[arg(long)]
        character: String,
        /// A scheme id, or `LEFT/RIGHT` for a split face made at run time.
        #[arg(long)]
        scheme: String,
        /// A pose, or a blend: `smile_open=0.6,aah=0.4`.
        #[arg(long)]
        pose: Option<String>,
        /// Head rotation X,Y,Z in degrees.
        #[arg(long, value_delimiter = ',', default_values_t = [0.0, 0.0, 0.0])]
        rotate: Vec<f32>,
        /// 1 frames the whole head; larger values close in on its centre.
        #[arg(long, default_value_t = 1.0)]
        zoom: f32,
        /// square, round, quad, triangle, gaussian or sphere.
        #[arg(long, default_value = "round")]
        shape: Shape,
        /// Picture size, WIDTHxHEIGHT.
        #[arg(long, default_value = "640x480")]
        size: String,
        /// Level-of-detail threshold: splats smaller than this many pixels.
        #[arg(long, default_value_t = 1.0)]
        threshold: f32,
        /// Draw splats at most this many pixels across with the compute
        /// rasteriser (0: every splat by the raster draw).
        #[arg(long, default_value_t = 0.0)]
        small: f32,
        /// The paint as it is, without the portrait lights.
        #[arg(long)]
        unlit: bool,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Every character by scheme and pose on one labelled sheet, to approve a pack.
    ContactSheet {
        #[command(flatten)]
        pack: PackArgs,
        /// Pixels per picture (square).
        #[arg(long, default_value_t = 240)]
        cell: u32,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Run the exhibit: fullscreen, Fifo, the attract loop until a visitor
    /// presses. Without --pack it plays the library's current pack (else
    /// the previous, else the built-in one) and imports packs that appear
    /// in the config's import directory.
    Play {
        /// Play this pack file instead of the library's (development).
        #[arg(long)]
        pack: Option<PathBuf>,
        /// With --pack: the minisign public key it must be signed with.
        #[arg(long, requires = "pack")]
        key: Option<PathBuf>,
        #[command(flatten)]
        library: LibraryArgs,
        /// Kiosk config (buttons, hours, packs); the built-in one when absent.
        #[arg(long)]
        config: Option<PathBuf>,
        /// A window of WIDTHxHEIGHT instead of fullscreen (Escape quits).
        #[arg(long)]
        windowed: Option<String>,
        /// Stop after this many frames.
        #[arg(long)]
        frames: Option<u64>,
        /// square, round, quad, triangle, gaussian or sphere.
        #[arg(long, default_value = "round")]
        shape: Shape,
        /// Hard cap on splats per frame.
        #[arg(long, default_value_t = 4_000_000)]
        splat_budget: u32,
        /// Write the frame-time figures here as JSON when the player stops.
        #[arg(long)]
        report: Option<PathBuf>,
        /// The panel's serial port or udev symlink.
        #[arg(long, default_value = "/dev/lianpu-panel")]
        panel: PathBuf,
        /// Do not look for the panel's HID interface.
        #[arg(long)]
        no_hid: bool,
        /// No sound, even where there is a sound card.
        #[arg(long)]
        no_sound: bool,
        /// Tests only: the frame loop hangs after this many frames (the
        /// systemd watchdog test).
        #[arg(long, hide = true)]
        test_hang_after: Option<u64>,
        /// Tests only: the GPU device is destroyed after this many frames,
        /// as a driver reset would lose it (the recovery test).
        #[arg(long, hide = true)]
        test_lose_gpu_after: Option<u64>,
        /// No window, no panel: the same show offscreen on a simulated
        /// clock (one display interval per frame), printing the process's
        /// memory, descriptors and GPU bytes (soak runs, CI). Needs --frames.
        #[arg(long, requires = "frames")]
        headless: bool,
        /// The headless picture's size.
        #[arg(long, default_value = "320x180")]
        size: String,
        /// Headless: a random visitor's action every this many frames (0: none).
        #[arg(long, default_value_t = 0)]
        actions_every: u64,
        /// Headless: sample memory every this many frames.
        #[arg(long, default_value_t = 1000)]
        sample_every: u64,
    },
    /// Install a pack into the library, as a stick in the import directory
    /// would: its signature first, then every member streamed and hashed
    /// into staging, the whole checked, then switched in atomically.
    Import {
        pack: PathBuf,
        #[command(flatten)]
        library: LibraryArgs,
        /// The kiosk config naming the library, exhibit and trusted keys.
        #[arg(long, default_value = DEFAULT_CONFIG)]
        config: PathBuf,
        /// Install it even if it is not newer than the installed pack.
        #[arg(long)]
        force: bool,
    },
    /// The installed packs: which is current and previous, their versions and signers.
    Packs {
        #[command(flatten)]
        library: LibraryArgs,
        #[arg(long, default_value = DEFAULT_CONFIG)]
        config: PathBuf,
    },
    /// Play the previous pack again (the current one becomes the previous).
    Rollback {
        #[command(flatten)]
        library: LibraryArgs,
        #[arg(long, default_value = DEFAULT_CONFIG)]
        config: PathBuf,
    },
    /// Check a kiosk config: every mistake with its file and line, and
    /// with --pack, buttons naming characters the pack does not have.
    CheckConfig {
        config: PathBuf,
        #[arg(long)]
        pack: Option<PathBuf>,
        #[arg(long)]
        key: Option<PathBuf>,
    },
    /// Frame-time figures of the GPU, CPU-reference and draw-everything paths.
    Bench {
        /// Packs to measure (one per sample count); the first character of each.
        #[arg(long, required = true)]
        pack: Vec<PathBuf>,
        #[arg(long)]
        key: Option<PathBuf>,
        /// Timed frames per path and scene (after two warm-up frames).
        #[arg(long, default_value_t = 30)]
        frames: usize,
        /// Stop a path after this many seconds (at least three frames).
        #[arg(long, default_value_t = 8.0)]
        max_seconds: f32,
        #[arg(long, default_value_t = 1.0)]
        threshold: f32,
        /// The hybrid path draws splats at most this many pixels across
        /// with the compute rasteriser.
        #[arg(long, default_value_t = 3.0)]
        small: f32,
        /// Only the scenes whose name contains this (e.g. 1280x720).
        #[arg(long)]
        scenes: Option<String>,
        /// square, round, quad, triangle, gaussian or sphere.
        #[arg(long, default_value = "round")]
        shape: Shape,
        /// Also run the LOD controller at this rate (first pack).
        #[arg(long)]
        controller_fps: Option<f32>,
        /// The LOD controller run's picture size.
        #[arg(long, default_value = "1280x720")]
        controller_size: String,
        /// Write the figures as JSON here (the table goes to stdout).
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .context("--size is WIDTHxHEIGHT, e.g. 640x480")?;
    let (w, h): (u32, u32) = (w.parse()?, h.parse()?);
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        bail!("--size {w}x{h}: each side must be 16 to 8192 pixels");
    }
    Ok((w, h))
}

fn offscreen_gpu() -> Result<(Gpu, Renderer)> {
    let gpu = Gpu::new()?;
    tracing::info!(
        "GPU: {} ({:?})",
        gpu.adapter_info.name,
        gpu.adapter_info.backend
    );
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    Ok((gpu, renderer))
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render {
            pack,
            character,
            scheme,
            pose,
            rotate,
            zoom,
            shape,
            size,
            threshold,
            small,
            unlit,
            output,
        } => {
            let rotation: [f32; 3] = rotate
                .try_into()
                .ok()
                .context("--rotate takes three angles, X,Y,Z in degrees")?;
            let (w, h) = parse_size(&size)?;
            let loaded = pack.open()?;
            let ch = Character::load(&loaded, &character)?;
            let colours = ch.colours(&loaded, &scheme)?;
            let weights = match &pose {
                Some(p) => ch.parse_pose(p).map_err(anyhow::Error::msg)?,
                None => Vec::new(),
            };
            let (gpu, renderer) = offscreen_gpu()?;
            let tree = loaded.tree(&ch.entry)?;
            let mut face = Face::new(&gpu, &renderer, &tree, &colours)?;
            let target = Target::new(&gpu, &renderer, w, h);
            let shot = Shot {
                weights,
                rotation,
                zoom,
                shape,
                threshold_px: threshold,
                small_px: small,
                light: if unlit {
                    Lighting::UNLIT
                } else {
                    Lighting::default()
                },
            };
            let (rgba, drawn) = offscreen::render(&gpu, &renderer, &mut face, &ch, &shot, &target)?;
            offscreen::write_png(&output, w, h, &rgba)?;
            println!(
                "wrote {} ({w}x{h}, {drawn} {shape} splats of {} nodes, on {})",
                output.display(),
                tree.node_count(),
                gpu.adapter_info.name
            );
        }
        Command::ContactSheet { pack, cell, output } => {
            if !(64..=1024).contains(&cell) {
                bail!("--cell {cell}: must be 64 to 1024 pixels");
            }
            let loaded = pack.open()?;
            let (gpu, renderer) = offscreen_gpu()?;
            let (canvas, fig) = offscreen::contact_sheet(&gpu, &renderer, &loaded, cell)?;
            offscreen::write_png(&output, canvas.width, canvas.height, &canvas.rgba)?;
            println!(
                "wrote {} ({}x{}, {} characters, {} pictures)",
                output.display(),
                fig.width,
                fig.height,
                fig.characters,
                fig.pictures
            );
        }
        Command::Play {
            pack,
            key,
            library,
            config,
            windowed,
            frames,
            shape,
            splat_budget,
            report,
            panel,
            no_hid,
            no_sound,
            test_hang_after,
            test_lose_gpu_after,
            headless,
            size,
            actions_every,
            sample_every,
        } => {
            let config = config.as_deref().map(exhibit::load_config);
            let packs = match &pack {
                Some(p) => Packs::File(Arc::new(
                    PackArgs {
                        pack: p.clone(),
                        key,
                    }
                    .open()?,
                )),
                None => Packs::Library(library.overrides()),
            };
            let exhibit = Exhibit {
                packs,
                config,
                windowed: windowed.as_deref().map(parse_size).transpose()?,
                frames,
                show: ShowOptions {
                    shape,
                    splat_budget,
                    ..ShowOptions::default()
                },
                report,
                panel,
                hid: !no_hid,
                sound: !no_sound,
                hang_after: test_hang_after,
                lose_gpu_after: test_lose_gpu_after,
                headless: headless
                    .then(|| -> Result<_> {
                        Ok(exhibit::Headless {
                            size: parse_size(&size)?,
                            actions_every,
                            sample_every,
                        })
                    })
                    .transpose()?,
            };
            exhibit.run()?;
        }
        Command::Import {
            pack,
            library,
            config,
            force,
        } => {
            let s = library.settings(&config)?;
            let lib = lianpu_packs::Library::open(&s.library)?;
            let shown = pack.display().to_string();
            let mut last = 0u64;
            let outcome = lianpu_packs::import(&lib, &pack, &s.policy, force, &mut |p| {
                let pct = 100 * p.done / p.total.max(1);
                if pct >= last + 25 {
                    last = pct;
                    eprintln!("{shown}: {pct}% of {} bytes", p.total);
                }
            })
            .with_context(|| format!("{shown}: refused; nothing installed changed"))?;
            match outcome {
                lianpu_packs::Outcome::Installed { summary, path } => println!(
                    "installed {summary} as {}; a running player switches to it after its clip",
                    path.display()
                ),
                lianpu_packs::Outcome::AlreadyCurrent { summary } => {
                    println!("already installed, nothing to do: {summary}")
                }
            }
        }
        Command::Packs { library, config } => {
            let s = library.settings(&config)?;
            for line in installed::list(&s).map_err(anyhow::Error::msg)? {
                println!("{line}");
            }
        }
        Command::Rollback { library, config } => {
            let s = library.settings(&config)?;
            let lib = lianpu_packs::Library::open(&s.library)?;
            let lock = lib.lock()?;
            let now = lib.rollback(&lock)?;
            drop(lock);
            println!(
                "rolled back: {} is current; a running player switches to it after its clip",
                now.display()
            );
        }
        Command::CheckConfig { config, pack, key } => {
            let shown = config.display().to_string();
            let text = lianpu_player::library::read_small_text(&config, 1 << 20)?;
            let mut mistakes = match KioskConfig::parse(&text) {
                Ok(c) => match &pack {
                    Some(p) => {
                        let loaded = PackArgs {
                            pack: p.clone(),
                            key,
                        }
                        .open()?;
                        let ids: Vec<&str> = loaded
                            .manifest
                            .characters
                            .iter()
                            .map(|c| c.id.as_str())
                            .collect();
                        c.check_against(&ids)
                    }
                    None => Vec::new(),
                },
                Err(e) => vec![e],
            };
            mistakes.sort_by_key(|m| m.line);
            for m in &mistakes {
                println!("{shown}:{}: {}", m.line, m.message);
            }
            if !mistakes.is_empty() {
                bail!("{shown}: {} mistake(s)", mistakes.len());
            }
            println!("{shown}: no mistakes");
        }
        Command::Bench {
            pack,
            key,
            frames,
            max_seconds,
            threshold,
            small,
            scenes,
            shape,
            controller_fps,
            controller_size,
            json,
        } => {
            let packs = pack
                .iter()
                .map(|p| {
                    PackArgs {
                        pack: p.clone(),
                        key: key.clone(),
                    }
                    .open()
                })
                .collect::<Result<Vec<_>>>()?;
            let (gpu, renderer) = offscreen_gpu()?;
            bench::run_command(
                &gpu,
                &renderer,
                &packs,
                &bench::Settings {
                    frames,
                    max_seconds,
                    threshold_px: threshold,
                    small_px: small,
                    shape,
                },
                scenes.as_deref(),
                controller_fps
                    .map(|fps| Ok::<_, anyhow::Error>((fps, parse_size(&controller_size)?)))
                    .transpose()?,
                json.as_deref(),
            )?;
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    // Before any allocation worth keeping: see `memory` on the soak.
    let tuned = lianpu_player::memory::tune_allocator();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("LIANPU_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, not in the journal.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    if !tuned {
        tracing::debug!("the allocator's thresholds are its own (not glibc)");
    }
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
