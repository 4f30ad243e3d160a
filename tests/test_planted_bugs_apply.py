"""Every planted bug of tests/planted_bugs.py still names code that exists, exactly once.

The planted-bug run (``python tests/planted_bugs.py``) takes minutes and is not part of ``make test``;
without this check a refactor that moves the targeted code would leave the variants testing nothing
until someone ran the script.  Whether each planted bug is caught is the script's job."""

from __future__ import annotations

import pytest

import planted_bugs


@pytest.mark.parametrize("name", sorted(planted_bugs.BUGS))
def test_the_planted_text_occurs_once(name):
    rel, old, new = planted_bugs.BUGS[name]
    text = (planted_bugs.ROOT / rel).read_text()
    assert text.count(old) == 1, f"{name!r}: its text occurs {text.count(old)} times in {rel}; update planted_bugs.BUGS"
    assert old != new
