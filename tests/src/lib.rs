//! The simulated control panel: the panel's own logic (`PanelCore`, as
//! the firmware runs it) at a 1 kHz scan on a thread, speaking the framed
//! serial protocol over a real pseudo-terminal whose slave end is reached
//! through a symlink, as udev names the real panel. Buttons are pressed by
//! calls (tests) or by keys (the interactive binary); the panel can be
//! unplugged and plugged back, fed garbage, or made to speak another
//! protocol version.

use std::os::fd::{AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use lianpu_panel_protocol::debounce::DebounceConfig;
use lianpu_panel_protocol::frame::{self, MAX_FRAME};
use lianpu_panel_protocol::message::{LedMode, Message, CAP_BREATHE, CAP_LEDS};
use lianpu_panel_protocol::panel::{Exchange, PanelCore};

pub const FIRMWARE: [u8; 3] = [0, 1, 0];
pub const BUTTONS: u8 = 7;

enum Cmd {
    Raw(u16),
    Bytes(Vec<u8>),
    Unplug,
    Replug,
    Stop,
}

/// What the simulated panel has seen from the player.
#[derive(Default, Debug)]
pub struct Seen {
    pub messages: Vec<Message>,
    pub leds: [Option<LedMode>; 16],
    /// When each Buttons message left the panel: (seq, instant).
    pub sent: Vec<(u8, Instant)>,
    /// The bitmap of each Buttons message the panel sent, in order.
    pub bitmaps: Vec<u16>,
}

pub struct SimPanel {
    pub link: PathBuf,
    cmds: Sender<Cmd>,
    pub seen: Arc<Mutex<Seen>>,
    raw: u16,
    thread: Option<std::thread::JoinHandle<()>>,
}

struct Pty {
    master: std::fs::File,
    // Held open so the line stays up while the player reconnects.
    _slave: OwnedFd,
}

fn open_pty(link: &Path) -> std::io::Result<Pty> {
    use nix::sys::termios;
    let p = nix::pty::openpty(None, None).map_err(std::io::Error::from)?;
    let mut t = termios::tcgetattr(&p.slave).map_err(std::io::Error::from)?;
    termios::cfmakeraw(&mut t);
    termios::tcsetattr(&p.slave, termios::SetArg::TCSANOW, &t).map_err(std::io::Error::from)?;
    let name = nix::unistd::ttyname(&p.slave).map_err(std::io::Error::from)?;
    let flags = nix::fcntl::fcntl(p.master.as_raw_fd(), nix::fcntl::FcntlArg::F_GETFL)
        .map_err(std::io::Error::from)?;
    nix::fcntl::fcntl(
        p.master.as_raw_fd(),
        nix::fcntl::FcntlArg::F_SETFL(
            nix::fcntl::OFlag::from_bits_truncate(flags) | nix::fcntl::OFlag::O_NONBLOCK,
        ),
    )
    .map_err(std::io::Error::from)?;
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(&name, link)?;
    Ok(Pty {
        master: std::fs::File::from(p.master),
        _slave: p.slave,
    })
}

fn encode(msg: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = frame::encode(msg, &mut buf);
    buf[..n].to_vec()
}

impl SimPanel {
    /// A panel speaking this crate's protocol version.
    pub fn start(link: &Path) -> std::io::Result<SimPanel> {
        SimPanel::start_speaking(link, None)
    }

    /// A panel that says it speaks `protocol` (major, minor) instead.
    pub fn start_speaking(link: &Path, protocol: Option<(u8, u8)>) -> std::io::Result<SimPanel> {
        let pty = open_pty(link)?;
        let (cmds, rx) = mpsc::channel();
        let seen = Arc::new(Mutex::new(Seen::default()));
        let s = seen.clone();
        let l = link.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("sim-panel".into())
            .spawn(move || run(pty, l, rx, s, protocol))?;
        Ok(SimPanel {
            link: link.to_path_buf(),
            cmds,
            seen,
            raw: 0,
            thread: Some(thread),
        })
    }

    /// Sets the raw button lines (bit i: button i down), as wired.
    pub fn set(&mut self, raw: u16) {
        self.raw = raw;
        let _ = self.cmds.send(Cmd::Raw(raw));
    }

    pub fn press(&mut self, button: u8) {
        self.set(self.raw | 1 << button);
    }

    pub fn release(&mut self, button: u8) {
        self.set(self.raw & !(1 << button));
    }

    /// Writes bytes on the line as they are (garbage, torn frames).
    pub fn send_raw(&self, bytes: Vec<u8>) {
        let _ = self.cmds.send(Cmd::Bytes(bytes));
    }

    /// Pulls the cable: the line goes away and the symlink with it.
    pub fn unplug(&self) {
        let _ = self.cmds.send(Cmd::Unplug);
    }

    /// Plugs it back: a new line behind the same symlink.
    pub fn replug(&self) {
        let _ = self.cmds.send(Cmd::Replug);
    }

    pub fn led(&self, button: usize) -> Option<LedMode> {
        self.seen.lock().unwrap().leds[button]
    }
}

impl Drop for SimPanel {
    fn drop(&mut self) {
        let _ = self.cmds.send(Cmd::Stop);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.link);
    }
}

fn run(
    pty: Pty,
    link: PathBuf,
    cmds: Receiver<Cmd>,
    seen: Arc<Mutex<Seen>>,
    protocol: Option<(u8, u8)>,
) {
    use std::io::{Read, Write};
    let start = Instant::now();
    // A pseudo-terminal has no HID: the simulated panel does not claim it.
    // An emulated panel: SimLines over the wire set its raw lines, as the
    // harness's own calls do, through the same debounce and interference
    // filter as wired buttons (PROTOCOL.md, SimLines).
    let fresh = || {
        PanelCore::with_capabilities(
            FIRMWARE,
            BUTTONS,
            DebounceConfig::default(),
            CAP_LEDS | CAP_BREATHE,
        )
        .accepting_sim_lines()
    };
    let mut core = fresh();
    let hello = |core: &PanelCore| match (core.hello(), protocol) {
        (
            Message::Hello {
                firmware,
                buttons,
                capabilities,
                ..
            },
            Some((major, minor)),
        ) => Message::Hello {
            major,
            minor,
            firmware,
            buttons,
            capabilities,
        },
        (h, _) => h,
    };
    let hello_msg = hello(&core);
    let mut pty = Some(pty);
    if let Some(p) = pty.as_mut() {
        let _ = p.master.write_all(&encode(&hello_msg));
    }
    let mut raw = 0u16;
    let mut buf = [0u8; 1024];
    loop {
        // One scan per millisecond, as the firmware's loop.
        std::thread::sleep(Duration::from_micros(900));
        let now = start.elapsed().as_millis() as u32;
        while let Ok(cmd) = cmds.try_recv() {
            match cmd {
                Cmd::Raw(r) => raw = r,
                Cmd::Bytes(b) => {
                    if let Some(p) = pty.as_mut() {
                        // A flood may fill the line: keep writing until it drains.
                        let mut rest = &b[..];
                        while !rest.is_empty() {
                            match p.master.write(rest) {
                                Ok(n) => rest = &rest[n..],
                                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                                    std::thread::sleep(Duration::from_millis(1))
                                }
                                Err(_) => break,
                            }
                        }
                    }
                }
                Cmd::Unplug => {
                    pty = None;
                    let _ = std::fs::remove_file(&link);
                }
                Cmd::Replug => {
                    if pty.is_none() {
                        // A panel plugged back has been powered off: its
                        // LEDs are dark until the host sets them again.
                        core = fresh();
                        seen.lock().unwrap().leds = [None; 16];
                        pty = open_pty(&link).ok();
                        if let Some(p) = pty.as_mut() {
                            let _ = p.master.write_all(&encode(&hello_msg));
                        }
                    }
                }
                Cmd::Stop => return,
            }
        }
        let Some(p) = pty.as_mut() else {
            continue;
        };
        let (out, _) = core.scan(raw, now);
        for m in &out {
            if let Message::Buttons { seq, bitmap, .. } = m {
                let mut s = seen.lock().unwrap();
                s.sent.push((*seq, Instant::now()));
                s.bitmaps.push(*bitmap);
            }
            let _ = p.master.write_all(&encode(m));
        }
        match p.master.read(&mut buf) {
            Ok(n) => {
                let mut replies = Vec::new();
                core.receive_bytes_seen(&buf[..n], |e| match e {
                    Exchange::Received(msg) => {
                        let mut s = seen.lock().unwrap();
                        if let Message::Leds { mask, mode, .. } = *msg {
                            for b in 0..16 {
                                if mask & (1 << b) != 0 {
                                    s.leds[b] = Some(mode);
                                }
                            }
                        }
                        s.messages.push(*msg);
                    }
                    Exchange::Reply(Message::Hello { .. }) => replies.push(hello_msg),
                    Exchange::Reply(r) => replies.push(*r),
                });
                for r in replies {
                    let _ = p.master.write_all(&encode(&r));
                }
                if let Some(lines) = core.sim_lines.take() {
                    raw = lines;
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            // EIO: nobody has the slave open right now (between sessions).
            Err(_) => {}
        }
    }
}
