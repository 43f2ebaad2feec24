#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Pololu Maestro emulator on a pseudo-terminal (compact protocol).

Prints the device path for the driver on its first stdout line, then serves
until killed or stdin closes.  The emulator talks through pyserial: it opens
one pty's slave with serial.Serial, the driver opens a second pty's slave,
and a small select loop bridges the two masters (pyserial cannot open a
master side).  Virtual servos move towards their targets at the
configured speed (quarter-microseconds per 10 ms, 0 = instantly), and can
misbehave on demand:

  --mode normal   answer the protocol
  --mode silent   read commands, never answer
  --mode garbage  answer with wrong bytes (moving state 0x7f, short replies)
  --mode slow     move 20x slower than commanded

Commands: 0x84 set target, 0x87 set speed, 0x89 set acceleration,
0x90 get position (2 bytes LE), 0x93 get moving state (1 byte),
0xA1 get errors (2 bytes), 0xA2 go home.

Usage: maestro_emu.py [--mode M] [--channels N] [--log FILE]
"""
import argparse
import os
import select
import sys
import time
import tty

import serial  # Debian's python3-serial


class Maestro:
    def __init__(self, channels, mode):
        self.mode = mode
        self.target = [6000] * channels      # quarter-us; 1500 us centre
        self.pos = [6000.0] * channels
        self.speed = [0] * channels
        self.accel = [0] * channels
        self.errors = 0
        self.last = time.monotonic()
        self.log = []

    def step(self):
        now = time.monotonic()
        dt = now - self.last
        self.last = now
        for c in range(len(self.pos)):
            sp = self.speed[c]
            if sp == 0:
                self.pos[c] = float(self.target[c])
                continue
            rate = sp / 0.010 / (20.0 if self.mode == "slow" else 1.0)  # units per second
            d = self.target[c] - self.pos[c]
            mv = rate * dt
            self.pos[c] = float(self.target[c]) if abs(d) <= mv else self.pos[c] + (mv if d > 0 else -mv)

    def handle(self, buf):
        """Consume complete commands from buf; return (rest, reply)."""
        out = bytearray()
        i = 0
        while i < len(buf):
            cmd = buf[i]
            need = {0x84: 4, 0x87: 4, 0x89: 4, 0x90: 2, 0x93: 1, 0xA1: 1, 0xA2: 1}.get(cmd)
            if need is None:
                self.errors |= 0x0010  # serial protocol error
                i += 1
                continue
            if len(buf) - i < need:
                break
            a = buf[i:i + need]
            i += need
            self.log.append(bytes(a))
            ch = a[1] if need >= 2 else 0
            if need >= 2 and ch >= len(self.pos):
                self.errors |= 0x0040  # bad channel
                continue
            if cmd == 0x84:
                self.target[ch] = a[2] | (a[3] << 7)
                if self.speed[ch] == 0:
                    self.pos[ch] = float(self.target[ch])  # no speed limit: there at once
            elif cmd == 0x87:
                self.speed[ch] = a[2] | (a[3] << 7)
            elif cmd == 0x89:
                self.accel[ch] = a[2] | (a[3] << 7)
            elif cmd == 0x90:
                p = int(round(self.pos[ch]))
                out += bytes([p & 0xFF, p >> 8]) if self.mode != "garbage" else bytes([p & 0xFF])
            elif cmd == 0x93:
                moving = any(abs(self.pos[c] - self.target[c]) > 0.5 for c in range(len(self.pos)))
                out += bytes([1 if moving else 0]) if self.mode != "garbage" else b"\x7f"
            elif cmd == 0xA1:
                out += bytes([self.errors & 0xFF, self.errors >> 8])
                self.errors = 0
            elif cmd == 0xA2:
                self.target = [6000] * len(self.target)
        if self.mode == "silent":
            out = bytearray()
        return buf[i:], bytes(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mode", default="normal", choices=["normal", "silent", "garbage", "slow"])
    ap.add_argument("--channels", type=int, default=6)
    ap.add_argument("--log")
    args = ap.parse_args()
    # the emulator's side (pyserial) and the driver's side, bridged
    emu_master, emu_slave = os.openpty()
    drv_master, drv_slave = os.openpty()
    tty.setraw(emu_slave)
    tty.setraw(drv_slave)
    port = serial.Serial(os.ttyname(emu_slave), 9600, timeout=0)
    print(os.ttyname(drv_slave), flush=True)
    m = Maestro(args.channels, args.mode)
    pending = b""
    try:
        while True:
            r, _, _ = select.select([drv_master, emu_master, port.fileno(), sys.stdin], [], [], 0.005)
            m.step()
            if sys.stdin in r and not sys.stdin.readline():
                break  # the controlling process went away
            if drv_master in r:  # driver -> emulator
                try:
                    data = os.read(drv_master, 256)
                except OSError:
                    break
                os.write(emu_master, data)
            if emu_master in r:  # emulator -> driver
                os.write(drv_master, os.read(emu_master, 256))
            if port.fileno() in r:
                data = port.read(port.in_waiting or 1)
                pending, reply = m.handle(pending + data)
                if reply:
                    port.write(reply)
    finally:
        if args.log:
            with open(args.log, "w") as f:
                for c in m.log:
                    f.write(c.hex() + "\n")
        port.close()
        for fd in (emu_slave, drv_slave, emu_master, drv_master):
            os.close(fd)


if __name__ == "__main__":
    main()
