"""Opening an LCM URL, with its failure as an error rather than a line on stderr.

``DrakeLcm`` does not raise on a URL LCM cannot open (an unknown provider such as
``bogus://``, a bad multicast address, a log file that is not there): LCM prints its
reason to the process's stderr and the object goes on with a handle that never sends nor
receives, so a command would say it serves while nothing is heard. :func:`open_lcm`
catches those words.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile

from pydrake.lcm import DrakeLcm

__all__ = ["open_lcm"]

# LCM's own words on failure: "Error: LCM provider "bogus" not found", "Error: Bad
# multicast IP address ...", "... -- invalid URL [...]", "Error: Failed to open ...".
_FAILED = re.compile(r"error|invalid|fail|not found", re.IGNORECASE)


def open_lcm(url: str) -> DrakeLcm:
    """A ``DrakeLcm`` on ``url`` ("": LCM's default).

    What LCM prints while it opens the URL (to file descriptor 2, below Python) is read
    back: words of failure raise, anything else goes on to stderr as it was.

    Raises:
        ValueError: LCM cannot open ``url``; the message is LCM's, on one line.
    """
    sys.stderr.flush()
    with tempfile.TemporaryFile() as captured:
        saved = os.dup(2)
        try:
            os.dup2(captured.fileno(), 2)
            lcm = DrakeLcm(url)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        said = captured.read().decode(errors="replace")
    if _FAILED.search(said):
        raise ValueError(f"LCM cannot open {url!r}: {' '.join(said.split())}")
    if said:
        sys.stderr.write(said)
    return lcm
