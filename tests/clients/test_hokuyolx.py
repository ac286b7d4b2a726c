"""hokuyolx 0.9.0 (PyPI) against `rota-sim serve --urg-tcp` (docs/scip.md §5: `tsync=False,
convert_time=False` for a URG-04LX)."""
import os
import unittest

from hokuyolx import HokuyoLX
from hokuyolx.exceptions import HokuyoStatusException

import world

TOLERANCE_MM = 3  # noise `none`: only rounding differs


def pose():
    x, y, theta = (float(v) for v in os.environ["ROTA_START"].split(","))
    return x, y, theta


class HokuyolxTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        host, port = os.environ["ROTA_URG_TCP"].rsplit(":", 1)
        # The constructor sends PP (info) and BM (activate).
        cls.laser = HokuyoLX(tsync=False, convert_time=False, addr=(host, int(port)), timeout=5)
        cls.expected = world.expected_ranges(os.environ["ROTA_WORLD"], *pose())

    @classmethod
    def tearDownClass(cls):
        cls.laser.close()

    def assert_matches_world(self, scan):
        self.assertEqual(len(scan), 682)
        bad = [
            (i + world.AMIN, int(got), want)
            for i, (got, want) in enumerate(zip(scan, self.expected))
            if abs(int(got) - want) > TOLERANCE_MM
        ]
        self.assertEqual(bad, [], "steps (step, got mm, expected mm) off the world's geometry")
        # Not an empty scan that trivially matches: beyond 5.6 m the URG reports 0, but most of
        # this small scene is within range.
        self.assertGreater(sum(1 for v in scan if v > 0), 400)

    def test_1_parameters_from_pp(self):
        self.assertEqual((self.laser.amin, self.laser.amax, self.laser.aforw), (44, 725, 384))
        self.assertEqual(self.laser.ares, 1024)
        self.assertEqual((self.laser.dmin, self.laser.dmax), (20, 5600))
        self.assertIn("URG-04LX", self.laser.model)

    def test_2_version(self):
        vv = self.laser.version()
        self.assertIn("SERI", vv)
        self.assertIn("PROT", vv)

    def test_3_single_scans(self):
        for _ in range(3):
            _, scan = self.laser.get_dist()
            self.assert_matches_world(scan)

    def test_4_md_stream(self):
        pendings = []
        for scan, _, pending in self.laser.iter_dist(3):
            self.assert_matches_world(scan)
            pendings.append(pending)
        self.assertEqual(pendings, [2, 1, 0])

    def test_5_laser_off_after_the_stream_then_on_again(self):
        # A finished MD turns the laser off (SCIP 2.0): GD is refused with status 10 until BM.
        with self.assertRaises(HokuyoStatusException) as e:
            self.laser.get_dist()
        self.assertIn("10", str(e.exception))
        status, _ = self.laser.activate()
        self.assertEqual(status, 0)
        _, scan = self.laser.get_dist()
        self.assert_matches_world(scan)


if __name__ == "__main__":
    unittest.main()
