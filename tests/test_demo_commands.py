"""`cablekit demo`'s steps: each result folder stands on its own, so the demo can run again."""

from __future__ import annotations

from pathlib import Path

from cablekit.commands.demo import demo_commands


def test_no_demo_result_is_written_inside_another():
    """Each command replaces its ``--out`` folder whole on the next run, and refuses one that
    holds anything it did not write; a result inside another's folder would stop the demo's
    second run (it did: the reconstruction inside the multi-view study's folder)."""
    out = Path("demo_out")
    lines = [line for step in demo_commands(out, 0, 1).values() for line in step]
    outs = [Path(line[line.index("--out") + 1]) for line in lines]
    assert len(outs) == 6 and len(set(outs)) == 6
    for a in outs:
        assert a.parent == out
        for b in outs:
            assert a == b or b not in a.parents
    assert Path("demo_out/reconstruction") in outs
