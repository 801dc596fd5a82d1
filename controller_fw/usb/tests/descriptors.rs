//! The descriptors the panel sends, read back as a host reads them: the
//! firmware's own builder and classes (`lianpu_panel_usb::build`) on a bus
//! of this test's, answering GET_DESCRIPTOR control transfers on endpoint 0.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use usb_device::bus::{PollResult, UsbBus, UsbBusAllocator};
use usb_device::endpoint::{EndpointAddress, EndpointType};
use usb_device::{Result, UsbDirection, UsbError};

/// An endpoint as a class allocated it: address, type, packet size, interval.
type Allocated = (u8, EndpointType, u16, u8);

#[derive(Default)]
struct State {
    next_ep: [u8; 2],
    /// SETUP packets the "host" sends, one per transfer.
    setups: VecDeque<[u8; 8]>,
    setup_pending: bool,
    in_complete: bool,
    /// An OUT zero-length packet (the status stage) waiting to be read.
    status_out: bool,
    /// Bytes written to endpoint 0 IN for the current transfer.
    written: Vec<u8>,
    done: Vec<Vec<u8>>,
    /// Endpoints as allocated: (address, type, max packet, interval).
    endpoints: Vec<Allocated>,
}

struct HostBus(Arc<Mutex<State>>);

impl UsbBus for HostBus {
    fn alloc_ep(
        &mut self,
        dir: UsbDirection,
        addr: Option<EndpointAddress>,
        ty: EndpointType,
        max_packet: u16,
        interval: u8,
    ) -> Result<EndpointAddress> {
        let mut s = self.0.lock().unwrap();
        let d = (dir == UsbDirection::In) as usize;
        let index = match addr {
            Some(a) => a.index(),
            None => {
                s.next_ep[d] += 1;
                s.next_ep[d] as usize
            }
        };
        let a = EndpointAddress::from_parts(index, dir);
        s.endpoints.push((u8::from(a), ty, max_packet, interval));
        Ok(a)
    }
    fn enable(&mut self) {}
    fn reset(&self) {}
    fn set_device_address(&self, _addr: u8) {}
    fn write(&self, ep: EndpointAddress, buf: &[u8]) -> Result<usize> {
        let mut s = self.0.lock().unwrap();
        if ep.index() == 0 {
            s.written.extend_from_slice(buf);
            s.in_complete = true;
        }
        Ok(buf.len())
    }
    fn read(&self, ep: EndpointAddress, buf: &mut [u8]) -> Result<usize> {
        let mut s = self.0.lock().unwrap();
        if ep.index() != 0 {
            return Err(UsbError::WouldBlock);
        }
        if s.setup_pending {
            s.setup_pending = false;
            let p = s.setups.pop_front().unwrap();
            buf[..8].copy_from_slice(&p);
            return Ok(8);
        }
        if s.status_out {
            s.status_out = false;
            return Ok(0);
        }
        Err(UsbError::WouldBlock)
    }
    fn set_stalled(&self, _ep: EndpointAddress, _stalled: bool) {}
    fn is_stalled(&self, _ep: EndpointAddress) -> bool {
        false
    }
    fn suspend(&self) {}
    fn resume(&self) {}
    fn poll(&self) -> PollResult {
        let mut s = self.0.lock().unwrap();
        if s.in_complete {
            s.in_complete = false;
            return PollResult::Data {
                ep_out: 0,
                ep_in_complete: 1,
                ep_setup: 0,
            };
        }
        if !s.setup_pending && !s.setups.is_empty() {
            // The previous transfer is over: keep what it sent.
            let w = std::mem::take(&mut s.written);
            if !w.is_empty() {
                s.done.push(w);
            }
            s.setup_pending = true;
            return PollResult::Data {
                ep_out: 1,
                ep_in_complete: 0,
                ep_setup: 1,
            };
        }
        PollResult::None
    }
}

fn get_descriptor(kind: u8, index: u8, length: u16) -> [u8; 8] {
    let [l0, l1] = length.to_le_bytes();
    [0x80, 6, index, kind, 0, 0, l0, l1]
}

/// The device and configuration descriptors, as the firmware's builder
/// answers them.
fn read_descriptors() -> (Vec<u8>, Vec<u8>, Vec<Allocated>) {
    let mut state = State::default();
    state.setups.push_back(get_descriptor(1, 0, 18));
    state.setups.push_back(get_descriptor(2, 0, 255));
    // A last, harmless request so that the second transfer is closed.
    state.setups.push_back(get_descriptor(1, 0, 18));
    let shared = Arc::new(Mutex::new(state));
    let bus = UsbBusAllocator::new(HostBus(shared.clone()));
    let mut panel = lianpu_panel_usb::build(&bus, "LP-0123456789ABCDEF");
    for _ in 0..1000 {
        panel.device.poll(&mut [&mut panel.serial, &mut panel.hid]);
    }
    let s = shared.lock().unwrap();
    assert!(
        s.done.len() >= 2,
        "the device answered {} transfers",
        s.done.len()
    );
    (s.done[0].clone(), s.done[1].clone(), s.endpoints.clone())
}

#[test]
fn the_panel_describes_itself_as_a_composite_with_iads() {
    let (device, config, endpoints) = read_descriptors();
    eprintln!("device descriptor {device:02x?}\nconfiguration {config:02x?}");
    assert_eq!(device.len(), 18, "device descriptor: {device:02x?}");
    assert_eq!(device[1], 1);
    // bMaxPacketSize0: the configuration header fits one control packet.
    assert_eq!(
        device[7], 64,
        "endpoint 0 takes {} bytes a packet",
        device[7]
    );
    assert!(
        endpoints.iter().any(|&(addr, ty, size, _)| addr & 0x7F == 0
            && ty == usb_device::endpoint::EndpointType::Control
            && size == 64),
        "endpoint 0 allocated as {endpoints:?}"
    );
    assert_eq!(
        device[4..7],
        [0xEF, 0x02, 0x01],
        "class EF/02/01 (a composite with interface associations)"
    );
    assert_eq!(
        u16::from_le_bytes([device[8], device[9]]),
        lianpu_panel_protocol::USB_VID
    );
    assert_eq!(
        u16::from_le_bytes([device[10], device[11]]),
        lianpu_panel_protocol::USB_PID
    );

    assert_eq!(config[1], 2, "a configuration descriptor");
    let total = u16::from_le_bytes([config[2], config[3]]) as usize;
    assert_eq!(total, config.len(), "wTotalLength is what was sent");
    assert!(
        total <= 128,
        "{total} bytes: more than usb-device's control buffer"
    );
    // Walk the descriptors: (type, bytes).
    let mut items = Vec::new();
    let mut i = 0;
    while i < config.len() {
        let len = config[i] as usize;
        assert!(
            len >= 2 && i + len <= config.len(),
            "a broken descriptor at byte {i}"
        );
        items.push((config[i + 1], config[i..i + len].to_vec()));
        i += len;
    }
    let interfaces: Vec<&Vec<u8>> = items
        .iter()
        .filter(|(t, _)| *t == 4)
        .map(|(_, d)| d)
        .collect();
    assert_eq!(config[4] as usize, interfaces.len(), "bNumInterfaces");
    let cdc_first = items
        .iter()
        .position(|(t, d)| *t == 4 && d[5] == 0x02)
        .expect("a CDC communications interface");
    let iad = items
        .iter()
        .position(|(t, d)| *t == 0x0B && d[4] == 0x02)
        .expect("an interface association for CDC");
    assert!(
        iad < cdc_first,
        "the IAD must come before the CDC interfaces it groups"
    );
    assert_eq!(items[iad].1[3], 2, "the IAD groups two interfaces");
    assert!(
        items.iter().any(|(t, d)| *t == 4 && d[5] == 0x0A),
        "a CDC data interface"
    );
    let hid = items
        .iter()
        .position(|(t, d)| *t == 4 && d[5] == 0x03)
        .expect("a HID interface");
    let hid_desc = &items[hid + 1];
    assert_eq!(
        hid_desc.0, 0x21,
        "a HID descriptor follows the HID interface"
    );
    assert_eq!(
        u16::from_le_bytes([hid_desc.1[7], hid_desc.1[8]]) as usize,
        lianpu_panel_protocol::hid::REPORT_DESCRIPTOR.len(),
        "the HID descriptor names the report descriptor's length"
    );
    let hid_eps: Vec<&Vec<u8>> = items[hid + 1..]
        .iter()
        .take_while(|(t, _)| *t != 4)
        .filter(|(t, _)| *t == 5)
        .map(|(_, d)| d)
        .collect();
    assert!(!hid_eps.is_empty(), "the HID interface has endpoints");
    for ep in &hid_eps {
        assert_eq!(ep[3] & 3, 3, "HID endpoints are interrupt endpoints");
        assert_eq!(ep[6], 1, "polled every millisecond (bInterval 1)");
        assert_eq!(u16::from_le_bytes([ep[4], ep[5]]), 64, "64-byte packets");
    }
    // Every endpoint descriptor matches what the classes allocated.
    for (_, d) in items.iter().filter(|(t, _)| *t == 5) {
        let size = u16::from_le_bytes([d[4], d[5]]);
        assert!(
            endpoints.iter().any(|e| e.0 == d[2] && e.2 == size),
            "endpoint {:#04x} of {size} bytes was not allocated so",
            d[2]
        );
    }
}
