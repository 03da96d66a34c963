"""Simulation-based calibration (slow): 90 % intervals cover the truth at a rate consistent
with 90 % over 20 synthetic datasets."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


@pytest.mark.slow
def test_sbc_coverage_within_binomial_band():
    # 20 datasets x 12 physical parameters = 240 intervals; the band is the central 99 % of
    # Binomial(240, 0.9) (intervals of one dataset are correlated, which widens the true
    # spread a little; 99 % leaves room for that)
    import argparse

    import bench_identification as bench

    out = bench.sbc(20, argparse.Namespace(workers=None, sbc_samples=2000))
    lo, hi = out["band"]
    assert lo <= out["hits"] <= hi  # coverage only: wall time is benchmark material
