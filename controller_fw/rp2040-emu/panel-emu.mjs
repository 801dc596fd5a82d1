// The panel firmware's UF2 on an emulated RP2040 (rp2040js), with a USB
// host of our own. rp2040js's own host model (USBCDC) reads endpoint 0 in
// 8-byte packets and sends DTR to the device rather than the interface;
// this one does control transfers of any length, addressed as a real host
// does, and leaves what to ask (enumeration, the protocol) to its caller.
//
// It speaks JSON lines on stdin and stdout, one reply per command:
//   {"op":"boot"}                           power on again (into boot2; the boot ROM mapped)
//   {"op":"run","ms":N}                     run N ms of emulated time
//   {"op":"control","setup":"hex16","data":"hex"?,"ms":N?}
//                                           one control transfer; IN data back
//   {"op":"out","ep":N,"hex":"..."}         queue bytes for an OUT endpoint
//   {"op":"gpio","pin":N,"high":bool}       drive an input line
//   {"op":"pwm","pin":N}                    what drives the pin and its duty
//   {"op":"cpu"}                            this process's CPU time
//   {"op":"state"}                          the core's PC, and whether it waits (WFI)
// A reply carries the emulated time ("us") and the "events" seen since the last one: IN packets on
// endpoints 1 to 15 ({"ep","hex","us"}), bus resets and watchdog resets.
// Times ("us") are emulated microseconds since the first power-on.

import { createHash } from 'node:crypto';
import { readFileSync } from 'node:fs';
import { createInterface } from 'node:readline';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { RP2040, ConsoleLogger, LogLevel } from 'rp2040js';

const here = dirname(fileURLToPath(import.meta.url));
// bootrom-b1.bin: see NOTICE.md (pico-bootrom B1, as rp2040js's demo carries it).
const BOOTROM_SHA256 = '90b31e108faedfa6bbcfcc33ba05dac61e645108cfbbdc385f8dafc71fde44ae';
const FLASH_BASE = 0x10000000;
const WATCHDOG_BASE = 0x40058;
const NS_PER_CYCLE = 8; // 125 MHz, what the firmware's PLL sets
const FUNCSEL_PWM = 4;
function fail(message) {
  process.stderr.write(`panel-emu: ${message}\n`);
  process.exit(2);
}

function args() {
  const out = { uf2: null, bootrom: join(here, 'bootrom-b1.bin') };
  const argv = process.argv.slice(2);
  for (let i = 0; i < argv.length; i++) {
    if (argv[i] === '--uf2') out.uf2 = argv[++i];
    else if (argv[i] === '--bootrom') out.bootrom = argv[++i];
    else fail(`unknown argument ${argv[i]}`);
  }
  if (!out.uf2) fail('--uf2 FILE is required');
  return out;
}

function loadBootrom(path) {
  const bytes = readFileSync(path);
  const sum = createHash('sha256').update(bytes).digest('hex');
  if (sum !== BOOTROM_SHA256) {
    fail(`${path}: sha256 ${sum}, expected ${BOOTROM_SHA256} (the B1 boot ROM)`);
  }
  return new Uint32Array(bytes.buffer, bytes.byteOffset, bytes.length / 4);
}

// UF2 (https://github.com/microsoft/uf2): 512-byte blocks, each with its
// flash address and up to 476 bytes of payload.
function loadUf2(path) {
  const bytes = readFileSync(path);
  if (bytes.length === 0 || bytes.length % 512 !== 0) {
    fail(`${path}: ${bytes.length} bytes is not a whole number of 512-byte UF2 blocks`);
  }
  const blocks = [];
  for (let off = 0; off < bytes.length; off += 512) {
    const b = bytes.subarray(off, off + 512);
    const v = new DataView(b.buffer, b.byteOffset, 512);
    const ok =
      v.getUint32(0, true) === 0x0a324655 &&
      v.getUint32(4, true) === 0x9e5d5157 &&
      v.getUint32(508, true) === 0x0ab16f30;
    if (!ok) fail(`${path}: block ${off / 512} has not the UF2 magic numbers`);
    const flags = v.getUint32(8, true);
    if (flags & 1) continue; // "not main flash"
    const addr = v.getUint32(12, true);
    const size = v.getUint32(16, true);
    if (size > 476 || addr < FLASH_BASE) fail(`${path}: block ${off / 512} is out of flash`);
    blocks.push({ addr: addr - FLASH_BASE, data: b.subarray(32, 32 + size) });
  }
  return blocks;
}

const hex = (a) => Buffer.from(a).toString('hex');
const unhex = (s) => new Uint8Array(Buffer.from(s ?? '', 'hex'));

class Panel {
  constructor(bootrom, flash) {
    this.bootrom = bootrom;
    this.flash = flash;
    this.events = [];
    this.baseNs = 0; // emulated time before the latest power-on
    this.lines = new Map(); // input levels the host drives, kept across resets
    this.powerOn();
  }

  nowNs() {
    return this.baseNs + this.mcu.clock.nanos;
  }

  event(e) {
    this.events.push({ ...e, us: Math.round(this.nowNs() / 1000) });
  }

  powerOn() {
    if (this.mcu) this.baseNs += this.mcu.clock.nanos;
    const mcu = new RP2040();
    mcu.logger = new ConsoleLogger(LogLevel.Error);
    mcu.loadBootrom(this.bootrom);
    for (const { addr, data } of this.flash) mcu.flash.set(data, addr);
    // Unwired lines float; the panel's buttons have pull-ups to 3.3 V.
    for (let pin = 0; pin < 30; pin++) {
      mcu.gpio[pin].setInputValue(this.lines.get(pin) ?? true);
    }
    this.mcu = mcu;
    this.resetPending = false;
    this.control = null;
    this.outQueues = new Map();
    this.armed = new Map(); // OUT endpoints with a buffer waiting
    const usb = mcu.usbCtrl;
    usb.onUSBEnabled = () => usb.resetDevice();
    usb.onResetReceived = () => this.event({ kind: 'bus_reset' });
    usb.onEndpointWrite = (ep, buf) => this.onIn(ep, buf);
    usb.onEndpointRead = (ep, size) => this.onOutArmed(ep, size);
    const watchdog = mcu.peripherals[WATCHDOG_BASE];
    watchdog.onWatchdogTrigger = () => {
      // Stopped here as the reset stops it: rp2040js's periodic alarm
      // would fire again at the same instant, for ever.
      watchdog.alarm.enable = false;
      watchdog.timer.enable = false;
      this.resetPending = true;
    };
    // Into boot2 as the boot ROM leaves it, with the boot ROM mapped for
    // the flash functions the firmware looks up in its table (the unique
    // id). The boot ROM's own reset handler cannot boot here: rp2040js
    // reads the unmodelled CHIP_RESET as all ones (a debugger's restart:
    // the ROM waits for it), and its SSI gives no data for the reads that
    // load boot2 (check-image.py checks boot2's CRC instead).
    mcu.core.SP = 0x20041f00;
    mcu.core.PC = FLASH_BASE;
  }

  onIn(ep, buf) {
    if (ep !== 0) {
      this.event({ kind: 'in', ep, hex: hex(buf) });
      return;
    }
    const c = this.control;
    if (!c) return;
    if (c.in) {
      c.data.push(...buf);
      if (buf.length < c.maxPacket || c.data.length >= c.length) {
        c.dataDone = true;
        this.deliverOut(0);
      }
    } else if (buf.length === 0) {
      c.done = true; // the status stage of an OUT transfer
    }
  }

  onOutArmed(ep, size) {
    this.armed.set(ep, size);
    this.deliverOut(ep);
  }

  deliverOut(ep) {
    if (!this.armed.has(ep)) return;
    const size = this.armed.get(ep);
    if (ep === 0) {
      const c = this.control;
      if (!c) return;
      if (c.in) {
        if (!c.dataDone) return;
        // The status stage of an IN transfer: a zero-length OUT.
        this.armed.delete(0);
        this.mcu.usbCtrl.endpointReadDone(0, new Uint8Array(0));
        c.done = true;
        return;
      }
      if (c.outData.length === 0) return;
      const chunk = c.outData.subarray(0, Math.min(size, c.maxPacket));
      c.outData = c.outData.subarray(chunk.length);
      this.armed.delete(0);
      this.mcu.usbCtrl.endpointReadDone(0, chunk);
      return;
    }
    const q = this.outQueues.get(ep);
    if (!q || q.length === 0) return;
    const chunk = q.subarray(0, Math.min(size, 64));
    this.outQueues.set(ep, q.subarray(chunk.length));
    this.armed.delete(ep);
    this.mcu.usbCtrl.endpointReadDone(ep, chunk);
  }

  runFor(ns) {
    const end = this.nowNs() + ns;
    while (this.nowNs() < end) {
      const { core, clock } = this.mcu;
      if (core.waiting) {
        const left = end - this.nowNs();
        clock.tick(Math.max(1, Math.min(clock.nanosToNextAlarm, left)));
      } else {
        clock.tick(core.executeInstruction() * NS_PER_CYCLE);
      }
      if (this.resetPending) {
        // The hardware watchdog resets the chip: the host sees the device
        // go, and a new one enumerate.
        this.event({ kind: 'watchdog_reset' });
        this.powerOn();
      }
    }
  }

  controlTransfer(setup, data, ms) {
    const wLength = setup[6] | (setup[7] << 8);
    const c = {
      in: (setup[0] & 0x80) !== 0,
      length: wLength,
      maxPacket: 64,
      data: [],
      dataDone: wLength === 0,
      outData: data,
      done: false,
    };
    this.control = c;
    this.armed.delete(0);
    this.mcu.usbCtrl.sendSetupPacket(setup);
    const step = 100_000;
    for (let t = 0; t < ms * 1e6 && !c.done; t += step) this.runFor(step);
    this.control = null;
    if (!c.done) return { ok: false, error: `no ${c.in && !c.dataDone ? 'data' : 'status'} within ${ms} ms (stalled or not answered)`, hex: hex(c.data) };
    return { ok: true, hex: hex(c.data) };
  }

  pwm(pin) {
    const gp = this.mcu.gpio[pin];
    const slice = (pin >> 1) & 7;
    const channel = pin & 1 ? 'B' : 'A';
    const ch = this.mcu.pwm.channels[slice];
    const cc = channel === 'A' ? ch.cc & 0xffff : ch.cc >>> 16;
    return {
      ok: true,
      pwm_function: gp.functionSelect === FUNCSEL_PWM,
      slice,
      channel,
      enabled: (ch.csr & 1) !== 0,
      cc,
      top: ch.top,
      duty: cc / (ch.top + 1),
    };
  }
}

function handle(panel, cmd) {
  switch (cmd.op) {
    case 'boot':
      panel.powerOn();
      return { ok: true };
    case 'run':
      panel.runFor(cmd.ms * 1e6);
      return { ok: true };
    case 'control':
      return panel.controlTransfer(unhex(cmd.setup), unhex(cmd.data), cmd.ms ?? 50);
    case 'out': {
      const q = panel.outQueues.get(cmd.ep) ?? new Uint8Array(0);
      const add = unhex(cmd.hex);
      const joined = new Uint8Array(q.length + add.length);
      joined.set(q);
      joined.set(add, q.length);
      panel.outQueues.set(cmd.ep, joined);
      panel.deliverOut(cmd.ep);
      return { ok: true };
    }
    case 'gpio':
      panel.lines.set(cmd.pin, !!cmd.high);
      panel.mcu.gpio[cmd.pin].setInputValue(!!cmd.high);
      return { ok: true };
    case 'pwm':
      return panel.pwm(cmd.pin);
    case 'state':
      return { ok: true, pc: panel.mcu.core.PC.toString(16), waiting: panel.mcu.core.waiting };
    case 'cpu': {
      const u = process.cpuUsage();
      return { ok: true, cpu_ms: (u.user + u.system) / 1000, emulated_ms: panel.nowNs() / 1e6 };
    }
    default:
      return { ok: false, error: `unknown op ${cmd.op}` };
  }
}

const { uf2, bootrom } = args();
const panel = new Panel(loadBootrom(bootrom), loadUf2(uf2));
const rl = createInterface({ input: process.stdin });
rl.on('line', (line) => {
  if (!line.trim()) return;
  let reply;
  try {
    reply = handle(panel, JSON.parse(line));
  } catch (e) {
    reply = { ok: false, error: String(e && e.stack ? e.stack : e) };
  }
  reply.us = Math.round(panel.nowNs() / 1000);
  reply.events = panel.events;
  panel.events = [];
  process.stdout.write(JSON.stringify(reply) + '\n');
});
