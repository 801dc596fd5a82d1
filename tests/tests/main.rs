//! The end-to-end tests (the simulated panel over ptys, qemu, HID, the
//! client printed in PROTOCOL.md), one binary.

mod hid;
mod panel;
mod python_client;
mod qemu;
mod rp2040_emu;
