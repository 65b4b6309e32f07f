"""Studies built on evaluation and training: the comparison, the paper's outcome table and
figures, cube placement, the hold phase, the adversarial family, videos, result diffs and the
Ray loopback namespace.
"""
