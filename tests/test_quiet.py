"""hriml.quiet.fd1_silenced: what C code writes to fd 1 is dropped inside the block, and fd 1 comes back after it."""

import os

import pytest

from hriml.quiet import fd1_silenced


def test_fd1_is_silenced_inside_and_restored_after_also_on_error(capfd):
    with fd1_silenced():
        os.write(1, b"inside\n")
    os.write(1, b"after\n")
    with pytest.raises(RuntimeError), fd1_silenced():
        raise RuntimeError("boom")
    os.write(1, b"again\n")
    assert capfd.readouterr().out == "after\nagain\n"
