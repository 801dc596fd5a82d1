//! Lianpu control panel firmware (Raspberry Pi Pico, RP2040). One loop:
//! service USB (a composite device: HID for the button bitmap and LEDs,
//! CDC serial for the framed protocol), and once per millisecond scan the
//! buttons through `PanelCore` (the same logic the host tests and the
//! simulated panel run), send what it produces, and drive the LEDs by
//! hardware PWM. The hardware watchdog resets a hung panel within 100 ms.

#![no_std]
#![no_main]

mod pins;

use embedded_hal::digital::InputPin;
use lianpu_panel_protocol::debounce::DebounceConfig;
use lianpu_panel_protocol::hid::LedReport;
use lianpu_panel_protocol::link::SerialOut;
use lianpu_panel_protocol::panel::PanelCore;
use panic_halt as _;
use rp2040_hal::{self as hal, entry, fugit::ExtU32, pac, usb::UsbBus, Clock};
use usb_device::class_prelude::UsbBusAllocator;

/// The second-stage bootloader for the Pico's W25Q080 flash.
#[link_section = ".boot2"]
#[used]
pub static BOOT2: [u8; 256] = rp2040_boot2::BOOT_LOADER_W25Q080;

const XTAL_FREQ_HZ: u32 = 12_000_000;
const FIRMWARE: [u8; 3] = [0, 2, 0];

/// "LP-" and the unique id in hex.
fn serial_text(uid: &[u8; 8]) -> heapless::String<19> {
    const HEX: &[u8; 16] = b"0123456789ABCDEF";
    let mut s = heapless::String::new();
    let _ = s.push_str("LP-");
    for b in uid {
        let _ = s.push(HEX[(b >> 4) as usize] as char);
        let _ = s.push(HEX[(b & 15) as usize] as char);
    }
    s
}

#[entry]
fn main() -> ! {
    let mut pac = pac::Peripherals::take().unwrap();
    let mut watchdog = hal::Watchdog::new(pac.WATCHDOG);
    let clocks = hal::clocks::init_clocks_and_plls(
        XTAL_FREQ_HZ,
        pac.XOSC,
        pac.CLOCKS,
        pac.PLL_SYS,
        pac.PLL_USB,
        &mut pac.RESETS,
        &mut watchdog,
    )
    .ok()
    .unwrap();
    let sio = hal::Sio::new(pac.SIO);
    let gpio = hal::gpio::Pins::new(
        pac.IO_BANK0,
        pac.PADS_BANK0,
        sio.gpio_bank0,
        &mut pac.RESETS,
    );
    let pwm = hal::pwm::Slices::new(pac.PWM, &mut pac.RESETS);
    let pins::Wired {
        mut buttons,
        mut leds,
        #[cfg(feature = "stall-test")]
        mut stall,
    } = pins::take(gpio, pwm);
    let timer = hal::Timer::new(pac.TIMER, &mut pac.RESETS, &clocks);
    let _ = clocks.system_clock.freq();

    // Each panel's own serial number, from its flash chip's 64-bit unique
    // id, so that two panels on one host can be told apart. Read before
    // USB starts: nothing else may touch flash meanwhile.
    let mut uid = [0u8; 8];
    cortex_m::interrupt::free(|_| unsafe { rp2040_flash::flash::flash_unique_id(&mut uid, true) });
    let serial_number = serial_text(&uid);
    let bus = UsbBusAllocator::new(UsbBus::new(
        pac.USBCTRL_REGS,
        pac.USBCTRL_DPRAM,
        clocks.usb_clock,
        true,
        &mut pac.RESETS,
    ));
    // The same builder and classes the host test reads the descriptors of
    // (controller_fw/usb/tests/descriptors.rs).
    let lianpu_panel_usb::Panel {
        mut serial,
        mut hid,
        device: mut usb,
    } = lianpu_panel_usb::build(&bus, serial_number.as_str());

    let mut core = PanelCore::new(FIRMWARE, pins::BUTTONS as u8, DebounceConfig::default());
    let mut out = SerialOut::default();
    // The latest input report not yet taken by the host (before
    // enumeration, while suspended, or while nothing reads the device):
    // retried every pass, replaced by a newer one, never lost.
    let mut pending_report: Option<[u8; 4]> = None;
    let mut rx = [0u8; 64];
    let mut hid_out = [0u8; 64];
    let mut last_ms = u32::MAX;
    watchdog.start(100_000.micros());
    loop {
        if usb.poll(&mut [&mut serial, &mut hid]) {
            if let Ok(n) = serial.read(&mut rx) {
                core.receive_bytes(&rx[..n], |reply| out.reply(reply));
            }
            // The whole endpoint: a host may write more than the 5 bytes.
            if let Ok(n) = hid.pull_raw_output(&mut hid_out) {
                if let Ok(r) = LedReport::parse(&hid_out[..n]) {
                    core.receive_hid_leds(r);
                }
            }
            // LEDs set by a SET_REPORT control transfer (no report id
            // prefix in the buffer).
            if let Ok(info) = hid.pull_raw_report(&mut hid_out[1..]) {
                hid_out[0] = info.report_id;
                if let Ok(r) = LedReport::parse(&hid_out[..1 + info.len.min(63)]) {
                    core.receive_hid_leds(r);
                }
            }
        }
        // Only while a host holds the port open (DTR): a closed port
        // would fill with stale frames that the next host reads first.
        out.set_open(serial.dtr(), &core.hello());
        out.flush(|bytes| serial.write(bytes).unwrap_or(0));
        if let Some(r) = pending_report {
            if hid.push_raw_input(&r).is_ok() {
                pending_report = None;
            }
        }
        let now_us = timer.get_counter().ticks();
        let now_ms = (now_us / 1000) as u32;
        if now_ms == last_ms {
            continue;
        }
        last_ms = now_ms;
        #[cfg(feature = "stall-test")]
        if stall.is_low().unwrap_or(false) {
            // What a hung loop does: nothing, and no feeding.
            #[allow(clippy::empty_loop)]
            loop {}
        }
        watchdog.feed();
        let mut raw = 0u16;
        for (i, b) in buttons.iter_mut().enumerate() {
            if b.is_low().unwrap_or(false) {
                raw |= 1 << i;
            }
        }
        let (messages, report) = core.scan(raw, now_ms);
        if let Some(r) = report {
            let bytes = r.encode();
            if hid.push_raw_input(&bytes).is_err() {
                pending_report = Some(bytes);
            } else {
                pending_report = None;
            }
        }
        for m in &messages {
            out.send(m);
        }
        leds.set(&core.led_levels(now_ms));
    }
}
