#!/usr/bin/python3
"""A small Modbus TCP table emulator on Debian's python3-pymodbus (3.0).

It serves the register map of DESIGN.md section 4.5 independently of Lamina's
C++ emulator, so the driver is shown to work against a server that is not
ours. Its touch rule is synthetic and analytic: a sphere (default centre
150,150,25, radius 25 mm) probed by a stylus ball (default 1 mm); a probe move
stops where the ball centre first reaches distance R + r from the centre.
Moves take length / feed of machine time, divided by --time-scale.

Usage: pymodbus_table.py [--host 127.0.0.1] [--port 1502] [--time-scale K]
Prints "listening <port>" on stdout once bound (port 0 picks a free one).
"""

import argparse
import asyncio
import logging
import math
import signal
import sys
import time

import types

try:
    import serial  # noqa: F401  (pyserial: python3-serial)
    import serial_asyncio  # noqa: F401  (python3-serial-asyncio)
except ModuleNotFoundError:
    # pymodbus 3.0's server module imports pyserial at the top even for TCP,
    # and Debian's python3-pymodbus does not pull it in. Only the serial
    # server touches these names, so for a TCP table empty stand-ins suffice.
    sys.modules.setdefault("serial", types.ModuleType("serial"))
    stand_in = types.ModuleType("serial_asyncio")
    stand_in.create_serial_connection = None
    sys.modules["serial_asyncio"] = stand_in

from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext  # noqa: E402
from pymodbus.server.async_io import ModbusTcpServer  # noqa: E402

# Status bits and commands (DESIGN.md section 4.5).
READY, MOVING, IN_POSITION, TOUCHED, ALARM, HOMED, MISSED = (1 << b for b in range(7))
GO, STOP, HOME, CLEAR = 1, 2, 3, 4
ALARM_ENVELOPE, ALARM_CONTACT, ALARM_NOT_HOMED, ALARM_BAD = 1, 2, 3, 4


def to_words(mm):
    counts = int(round(mm * 1000)) & 0xFFFFFFFF
    return [counts >> 16, counts & 0xFFFF]


def from_words(high, low):
    counts = (high << 16) | low
    if counts & 0x80000000:
        counts -= 1 << 32
    return counts / 1000.0


class Table:
    """The machine: position, motion in progress, status flags."""

    def __init__(self, args):
        self.args = args
        self.position = [0.0, 0.0, 0.0]
        self.homed = False
        self.alarm = 0
        self.sequence = 0
        self.flags = 0  # IN_POSITION | TOUCHED | MISSED of the last motion
        self.touch = [0.0, 0.0, 0.0]
        self.motion = None  # (start, end, t0, duration_s, flags_at_end, touch)
        self.centre = [args.centre_x, args.centre_y, args.centre_z]
        self.reach = args.radius + args.stylus

    def now(self):
        return time.monotonic()

    def advance(self):
        if self.motion and self.now() - self.motion["t0"] >= self.motion["duration"]:
            m = self.motion
            self.position = list(m["end"])
            self.flags = m["flags"]
            if m["touch"] is not None:
                self.touch = list(m["touch"])
            if m.get("home"):
                self.homed = True
            self.motion = None
            self.sequence = (self.sequence + 1) & 0xFFFF

    def current_position(self):
        if not self.motion:
            return self.position
        m = self.motion
        f = min(1.0, (self.now() - m["t0"]) / m["duration"]) if m["duration"] > 0 else 1.0
        return [s + (e - s) * f for s, e in zip(m["start"], m["end"])]

    def first_contact(self, a, b):
        """Fraction along a->b where the ball first reaches the sphere, or None."""
        d = [y - x for x, y in zip(a, b)]
        f = [x - c for x, c in zip(a, self.centre)]
        qa = sum(v * v for v in d)
        qb = 2 * sum(u * v for u, v in zip(f, d))
        qc = sum(v * v for v in f) - self.reach ** 2
        if qa == 0:
            return None
        disc = qb * qb - 4 * qa * qc
        if disc < 0:
            return None
        t = (-qb - math.sqrt(disc)) / (2 * qa)
        return t if 0 <= t <= 1 else None

    def start(self, end, feed, flags, touch, home=False):
        start = list(self.position)
        length = math.dist(start, end)
        duration = length / (feed / 60.0) / self.args.time_scale if feed > 0 else 0
        self.flags = 0
        self.motion = {"start": start, "end": end, "t0": self.now(), "duration": duration,
                       "flags": flags, "touch": touch, "home": home}
        self.advance()

    def command(self, code, target, feed, mode):
        self.advance()
        if code == STOP:
            if self.motion:
                self.position = self.current_position()
                self.motion = None
                self.flags = 0
                self.sequence = (self.sequence + 1) & 0xFFFF
            return
        if code == CLEAR:
            self.alarm = 0
            return
        if self.motion or self.alarm:
            return
        if code == HOME:
            self.start([0.0, 0.0, 200.0], 6000, IN_POSITION, None, home=True)
            return
        if code != GO:
            self.alarm = ALARM_BAD
            return
        if not self.homed:
            self.alarm = ALARM_NOT_HOMED
            return
        if mode not in (0, 1) or feed <= 0:
            self.alarm = ALARM_BAD
            return
        if not all(0 <= v <= hi for v, hi in zip(target, (300, 300, 200))):
            self.alarm = ALARM_ENVELOPE
            return
        if math.dist(self.position, self.centre) < self.reach - 1e-6:
            self.alarm = ALARM_CONTACT
            return
        t = self.first_contact(self.position, target)
        if mode == 0:
            if t is not None:
                self.alarm = ALARM_CONTACT  # the move would collide
                return
            self.start(target, feed, IN_POSITION, None)
            return
        if t is None:
            self.start(target, feed, IN_POSITION | MISSED, None)
            return
        hit = [a + (b - a) * t for a, b in zip(self.position, target)]
        self.start(hit, feed, IN_POSITION | TOUCHED, hit)

    def inputs(self):
        self.advance()
        moving = self.motion is not None
        status = self.flags
        if moving:
            status |= MOVING
        elif not self.alarm:
            status |= READY
        if self.alarm:
            status |= ALARM
        if self.homed and not (moving and self.motion.get("home")):
            status |= HOMED
        words = [status, self.alarm, self.sequence]
        for v in self.current_position() + self.touch:
            words += to_words(v)
        return words


class InputBlock(ModbusSequentialDataBlock):
    def __init__(self, table):
        super().__init__(0, [0] * 15)
        self.table = table

    def getValues(self, address, count=1):
        self.values = self.table.inputs()
        return super().getValues(address, count)


class HoldingBlock(ModbusSequentialDataBlock):
    def __init__(self, table):
        super().__init__(0, [0] * 9)
        self.table = table

    def setValues(self, address, values):
        super().setValues(address, values)
        code = self.values[8]
        if code:
            self.values[8] = 0  # taken
            v = self.values
            target = [from_words(v[0], v[1]), from_words(v[2], v[3]), from_words(v[4], v[5])]
            self.table.command(code, target, v[6], v[7])


async def serve(args):
    table = Table(args)
    slave = ModbusSlaveContext(di=ModbusSequentialDataBlock(0, [0]), co=ModbusSequentialDataBlock(0, [0]),
                               hr=HoldingBlock(table), ir=InputBlock(table), zero_mode=True)
    context = ModbusServerContext(slaves=slave, single=True)
    server = ModbusTcpServer(context, address=(args.host, args.port), allow_reuse_address=True)
    task = asyncio.create_task(server.serve_forever())
    await server.serving
    port = server.server.sockets[0].getsockname()[1]
    print(f"listening {port}", flush=True)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    await stop.wait()
    await server.shutdown()
    task.cancel()


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=1502)
    p.add_argument("--time-scale", type=float, default=1.0)
    p.add_argument("--centre-x", type=float, default=150.0)
    p.add_argument("--centre-y", type=float, default=150.0)
    p.add_argument("--centre-z", type=float, default=25.0)
    p.add_argument("--radius", type=float, default=25.0)
    p.add_argument("--stylus", type=float, default=1.0)
    args = p.parse_args()
    # pymodbus logs each client's disconnect as an ERROR at shutdown; keep stderr for real failures.
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    if args.time_scale <= 0:
        sys.exit("pymodbus_table.py: --time-scale must be positive")
    try:
        asyncio.run(serve(args))
    except asyncio.CancelledError:
        pass


if __name__ == "__main__":
    main()
