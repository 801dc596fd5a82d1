//! The panel's USB device: a composite of CDC serial (the framed protocol)
//! and HID (the button bitmap and LEDs), with interface association
//! descriptors so that hosts bind both. Generic over the bus, so that the
//! descriptors the firmware sends can be read back on the host in tests.

#![no_std]

use lianpu_panel_protocol::hid::REPORT_DESCRIPTOR;
use lianpu_panel_protocol::{USB_PID, USB_VID};
use usb_device::bus::{UsbBus, UsbBusAllocator};
use usb_device::prelude::*;
use usbd_hid::hid_class::HIDClass;
use usbd_serial::SerialPort;

pub struct Panel<'a, B: UsbBus> {
    pub serial: SerialPort<'a, B>,
    pub hid: HIDClass<'a, B>,
    pub device: UsbDevice<'a, B>,
}

/// The classes and the device, in the order the firmware polls them.
pub fn build<'a, B: UsbBus>(bus: &'a UsbBusAllocator<B>, serial_number: &'a str) -> Panel<'a, B> {
    let serial = SerialPort::new(bus);
    // Polled every millisecond by the host: the 1 kHz report rate.
    let hid = HIDClass::new(bus, &REPORT_DESCRIPTOR, 1);
    let device = UsbDeviceBuilder::new(bus, UsbVidPid(USB_VID, USB_PID))
        .strings(&[StringDescriptors::default()
            .manufacturer("Lianpu")
            .product("Lianpu button panel")
            .serial_number(serial_number)])
        .expect("one language")
        .composite_with_iads()
        // 64 bytes on endpoint 0, as most full-speed devices: the whole
        // 9-byte configuration header in one packet (hosts that read it in
        // 8-byte packets, such as rp2040js's USB model, stalled on 8 + 1).
        .max_packet_size_0(64)
        .expect("64 is a full-speed control packet size")
        .build();
    Panel {
        serial,
        hid,
        device,
    }
}
