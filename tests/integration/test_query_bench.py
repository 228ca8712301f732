"""Queries on synthetic homes, through the real binary: `okrobot bench query --seeds 1-2 --json`
(the task queries on the cached maps, labels the homes lack, and the latency map of 200k voxels x
512-d, whose coarse first pass must give the full pass's answer: the bench fails otherwise)."""

import json
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import harness  # noqa: E402

class QueryBench(unittest.TestCase):
    """Latency is reported, not asserted (this machine is shared)."""

    @classmethod
    def setUpClass(cls):
        harness.require_binary(cls)
        cls.q = harness.bench("query", "--seeds", "1-2", "--runs", "20")
        print(json.dumps({k: cls.q[k] for k in ("top1_accuracy", "top1_accuracy_seen", "not_found_accuracy",
                                                 "query_p50_ms", "query_p99_ms", "full_pass_p99_ms",
                                                 "first_pass_exact_rows")}), file=sys.stderr)

    def test_keys(self):
        for key in ("top1_accuracy", "not_found_accuracy", "query_p50_ms", "query_p99_ms", "naive_p99_ms"):
            self.assertIn(key, self.q)

    def test_task_queries_are_answered_right(self):
        # The target, over every task query (the walk's looks let the scan see the objects).
        self.assertGreaterEqual(self.q["top1_accuracy"], 0.95, self.q["failures"])

    def test_queries_whose_objects_the_scan_saw_are_answered_right(self):
        self.assertGreater(self.q["queries_seen"], 0)
        self.assertGreaterEqual(self.q["top1_accuracy_seen"], 0.95, self.q["failures"])
        self.assertGreaterEqual(self.q["not_found_accuracy"], 0.95, self.q["failures"])

    def test_the_first_pass_leaves_few_rows_to_read_in_full(self):
        # One planted row (and rows that happen to score near it) of 200 000.
        self.assertLess(self.q["first_pass_exact_rows"], 2000)
        self.assertGreaterEqual(self.q["first_pass_exact_rows"], 1)


if __name__ == "__main__":
    harness.main()
