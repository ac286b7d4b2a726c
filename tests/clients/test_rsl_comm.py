"""rsl-comm-py 0.1.11 `UM7Serial` against `rota-sim serve --gp9-pty` (docs/gp9.md §4). GP9
addresses, re-declared from docs/gp9.md §2: DREG_HEALTH 0x55, CREG_COM_RATES5 0x05, EULER 0x78
(BL3, 19 bytes), POSITION 0x7B (BL4, 23 bytes); Euler int16 / 5215.18917 = radians."""
import math
import os
import struct
import time
import unittest

from rsl_comm_py.um7_serial import UM7Serial

HEALTH, RATES5, EULER, POSITION = 0x55, 0x05, 0x78, 0x7B
EULER_SCALE = 5215.18917


def pose():
    x, y, theta = (float(v) for v in os.environ["ROTA_START"].split(","))
    return x, y, theta


def angle_diff(a, b):
    return (a - b + math.pi) % (2 * math.pi) - math.pi


class RslCommTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dev = UM7Serial(port_name=os.environ["ROTA_GP9_PTY"])
        cls.dev.port.reset_input_buffer()

    @classmethod
    def tearDownClass(cls):
        cls.dev.port.close()

    def test_1_firmware_revision(self):
        self.assertEqual(self.dev.get_fw_revision, "OR1A")

    def test_2_health(self):
        ok, raw = self.dev.read_register(HEALTH)
        self.assertTrue(ok)
        (h,) = struct.unpack(">I", raw)
        self.assertEqual(h >> 26, 8, "satellites used")
        self.assertEqual((h >> 5) & 3, 3, "GPS_ST: good lock")
        self.assertEqual(h & 1, 0, "GPS packets are arriving")

    def test_3_rates_write_is_acknowledged_and_applied(self):
        # Euler 50 Hz, position 10 Hz.
        value = (50 << 16) | (10 << 8)
        self.assertTrue(self.dev.write_register(RATES5, value))
        ok, raw = self.dev.read_register(RATES5)
        self.assertTrue(ok)
        self.assertEqual(struct.unpack(">I", raw)[0], value)
        t0 = time.monotonic()
        n = 0
        for _ in self.dev.recv_broadcast_packet(EULER, 19, lambda p: p, num_packets=50,
                                                flush_buffer_on_start=True):
            n += 1
            if n == 50:
                break
        took = time.monotonic() - t0
        # 50 packets at 50 Hz: about a second (generous bounds for a loaded machine).
        self.assertGreater(took, 0.6, "Euler faster than configured")
        self.assertLess(took, 2.5, "Euler slower than configured")

    def test_4_euler_matches_true_heading(self):
        _, _, theta = pose()
        want_yaw = math.pi / 2 - theta  # NED yaw from north, clockwise (docs/interfaces.md)
        seen = 0
        for p in self.dev.recv_broadcast_packet(EULER, 19, lambda p: p, num_packets=5,
                                                flush_buffer_on_start=True):
            roll, pitch, yaw = struct.unpack(">hhh", p[5:11])
            self.assertEqual((roll, pitch), (0, 0))
            self.assertLess(abs(angle_diff(yaw / EULER_SCALE, want_yaw)), 0.002)
            seen += 1
            if seen == 5:
                break

    def test_5_position_matches_true_position_from_home(self):
        x, y, _ = pose()
        seen = 0
        for p in self.dev.recv_broadcast_packet(POSITION, 23, lambda p: p, num_packets=3,
                                                flush_buffer_on_start=True):
            north, east, up, _t = struct.unpack(">ffff", p[5:21])
            self.assertAlmostEqual(north, y, delta=1e-3)
            self.assertAlmostEqual(east, x, delta=1e-3)
            self.assertAlmostEqual(up, 0.0, delta=1e-3)
            seen += 1
            if seen == 3:
                break


if __name__ == "__main__":
    unittest.main()
