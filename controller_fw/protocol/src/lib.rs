//! The Lianpu control panel's protocol and logic, shared by the RP2040
//! firmware and the player. `no_std`, no allocation, no hardware: every part
//! runs under plain `cargo test` on the host. `../PROTOCOL.md` specifies the
//! bytes.

#![no_std]

pub mod debounce;
pub mod frame;
pub mod gestures;
pub mod hid;
pub mod leds;
pub mod link;
pub mod message;
pub mod panel;

/// The protocol version this crate speaks. A peer with another major
/// version is refused politely; minor versions only add messages, which an
/// older peer ignores.
pub const PROTOCOL_MAJOR: u8 = 1;
pub const PROTOCOL_MINOR: u8 = 2;

/// The panel's USB ids, for the firmware and for the hosts that look for
/// it: pid.codes' open-hardware vendor id and its test product id
/// (1209:0001, for testing, never for shipped devices; PROTOCOL.md,
/// "Finding the panel"). A production panel registers its own product id.
pub const USB_VID: u16 = 0x1209;
pub const USB_PID: u16 = 0x0001;

/// Buttons a panel may have (the HID bitmap is 16 bits).
pub const MAX_BUTTONS: usize = 16;
