"""workspace.Workspace: grow-only named buffers, handed out as views of the right shape and dtype."""
import numpy as np

from shadelab.workspace import Workspace


def test_the_same_request_gets_the_same_memory():
    ws = Workspace()
    a = ws.get("x", (4, 3), np.float64)
    a[:] = 7.0
    b = ws.get("x", (4, 3), np.float64)
    assert b.shape == (4, 3) and b.dtype == np.float64 and b.flags.c_contiguous
    assert np.shares_memory(a, b) and (b == 7.0).all()


def test_another_shape_or_dtype_gets_its_own_view_and_a_bigger_one_new_memory():
    ws = Workspace()
    a = ws.get("x", (4, 3), np.float64)
    small = ws.get("x", (2, 2), np.int32)             # fits: a view of the same buffer
    assert small.shape == (2, 2) and small.dtype == np.int32 and np.shares_memory(a, small)
    big = ws.get("x", (100, 3), np.float64)           # does not fit: a new buffer
    assert big.shape == (100, 3) and not np.shares_memory(a, big)
    again = ws.get("x", (4, 3), np.float64)           # now a view of the new buffer
    assert np.shares_memory(big, again) and not np.shares_memory(a, again)
    assert ws.get("y", (4, 3), np.float64) is not again


def test_clear_drops_the_buffers():
    ws = Workspace()
    a = ws.get("x", (8,), np.float32)
    ws.clear()
    assert not np.shares_memory(a, ws.get("x", (8,), np.float32))
