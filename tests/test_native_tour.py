"""The blocked Euler tour on its own: native/tests/euler_tour_check.cpp builds random trees
(paths, stars and everything between; blocks of 1 to ~30 tokens) and re-hangs random
subtrees the way pivots do, checking after every re-hang each node's subtree and potential
against a naive parent-array tree, the nodes reported as moved, and the blocks' links."""
from helpers import run_native_check


def test_rehangs_keep_every_subtree_and_potential_of_a_naive_tree(tmp_path):
    code, out, rows = run_native_check(
        "euler_tour_check", tmp_path,
        r"tour nodes (\d+) capacity (\d+) rehangs (\d+) mismatches (\d+) blocks (\d+) mergeable (\d+)")
    assert code == 0 and len(rows) == 12, out
    for nodes, capacity, rehangs, mismatches, blocks, mergeable in rows:
        assert mismatches == 0, (nodes, capacity)
        # The blocks stay few: at most about twice the fewest that could hold the tour.
        tokens = int(3 * nodes - 2)
        cap = int(capacity) or max(32, int((3 * nodes) ** 0.5 / 4))
        assert blocks <= 2 * -(-tokens // cap) + 2, (nodes, capacity, blocks)
