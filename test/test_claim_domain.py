"""Graph tests running at the same time (colcon tests two packages at once) never share a ROS
domain: claim_domain hands out domains under exclusive file locks that die with the process."""
import subprocess
import sys

from nabi_testing.graph_processes import DOMAINS, _claim, claim_domain

CHILD = """
import sys
from nabi_testing.graph_processes import claim_domain
print(" ".join(str(claim_domain(k)) for k in range(3)), flush=True)
sys.stdin.readline()
"""


def test_same_key_same_domain_other_keys_other_domains():
    a, b = claim_domain(("test_claim", 1)), claim_domain(("test_claim", 2))
    assert a == claim_domain(("test_claim", 1)) and a != b
    assert a in DOMAINS and b in DOMAINS and 0 not in (a, b)


def test_a_domain_another_process_holds_is_skipped_and_free_once_it_ends():
    child = subprocess.Popen([sys.executable, "-c", CHILD], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    try:
        theirs = [int(d) for d in child.stdout.readline().split()]
        assert len(set(theirs)) == 3
        others = [d for d in DOMAINS if d not in theirs]
        # asked for the child's domains first, this process must pass over all three
        ours = _claim(("test_claim_while", 0), theirs + others)
        assert ours not in theirs, f"domain {ours} is held by process {child.pid}"
    finally:
        child.stdin.close()
        assert child.wait(timeout=30) == 0
    # the child has ended, and its locks with it
    assert _claim(("test_claim_after", 0), theirs) in theirs
