"""The block search's scan order on its own (native/tests/scan_order_check.cpp): in source
order and scattered, for source counts from 1 to 70,001, one cycle visits every source once;
a search returns the first eligible source in scan order (in the scattered tail, first one
within 32 sources of the last pivot's two ends, and not one 33 away), and the search shared
with a partner thread returns the same arc and ends at the same place, scattered or not; the
shortlist's entries past its lists name the tied arcs kept beside them (source, target, cost)."""
import re

from helpers import run_native_check


def test_scan_orders_visit_every_source_once_and_shared_searches_agree(tmp_path):
    code, out, rows = run_native_check(
        "scan_order_check", tmp_path, r"scan sources (\d+) stride (\d+) cycles (\d+) mismatches (\d+)")
    assert code == 0 and len(rows) == 24, out
    assert all(m == 0 for *_, m in rows), out
    # The large counts run scattered (a stride other than 1) in half their cases.
    assert {n for n, stride, _, _ in rows if stride > 1} >= {4096.0, 65536.0, 70001.0}, out
    (cases, scattered, mismatches), = [
        tuple(map(int, m)) for m in re.findall(r"search cases (\d+) scattered searches (\d+) mismatches (\d+)", out)]
    assert cases == 24 and scattered > 100 and mismatches == 0, out
    (entries, tie_mismatches), = [
        tuple(map(int, m)) for m in re.findall(r"tie entries (\d+) mismatches (\d+)", out)]
    assert entries > 50 and tie_mismatches == 0, out
