//! The one kind of input the show takes from outside its frame loop: a
//! visitor's or technician's action, a staff message or notice, a pack
//! installed while playing, the panel's state. The window, the headless
//! show, the panel's thread and the import thread all speak it.

use std::sync::Arc;

use lianpu_kiosk::Action;

use crate::library::LoadedPack;

/// Input from outside the frame loop (the control panel's and the import
/// threads).
#[derive(Clone)]
pub enum Control {
    Act(Action),
    /// Something staff should see (a panel unplugged, garbled input).
    Message(String),
    /// A line for staff while something is under way; `None` clears it.
    Notice(Option<String>),
    /// A pack installed while playing: it plays from the end of the clip.
    Pack(Arc<LoadedPack>),
    /// The panel's connection and its garbled frames so far (for metrics).
    Panel {
        connected: bool,
        garbled: u64,
    },
}

impl std::fmt::Debug for Control {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Control::Act(a) => write!(f, "Act({a:?})"),
            Control::Message(m) => write!(f, "Message({m:?})"),
            Control::Notice(n) => write!(f, "Notice({n:?})"),
            Control::Pack(p) => write!(f, "Pack({} {})", p.manifest.name, p.manifest.version),
            Control::Panel { connected, garbled } => {
                write!(f, "Panel {{ connected: {connected}, garbled: {garbled} }}")
            }
        }
    }
}

impl PartialEq for Control {
    fn eq(&self, other: &Control) -> bool {
        match (self, other) {
            (Control::Act(a), Control::Act(b)) => a == b,
            (Control::Message(a), Control::Message(b)) => a == b,
            (Control::Notice(a), Control::Notice(b)) => a == b,
            (Control::Pack(a), Control::Pack(b)) => Arc::ptr_eq(a, b),
            (
                Control::Panel {
                    connected: a,
                    garbled: x,
                },
                Control::Panel {
                    connected: b,
                    garbled: y,
                },
            ) => a == b && x == y,
            _ => false,
        }
    }
}
