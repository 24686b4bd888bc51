"""What the small studies' command lines share (noise_study, voltage_limit): a comma-separated
list of non-negative numbers, refused in one line naming the study and the option."""
from __future__ import annotations

import math
import sys
from typing import List, Optional


def nonnegative_numbers(prog: str, option: str, text: str) -> Optional[List[float]]:
    """The numbers of ``--option`` (``text``: "0,1e-3,12"), or None after one error line on stderr
    (``prog: error: ...``) when one is not a finite number >= 0."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = None
    if values is None or any(not (v >= 0 and math.isfinite(v)) for v in values):
        print(f"{prog}: error: --{option} must be comma-separated finite numbers >= 0, got {text!r}", file=sys.stderr)
        return None
    return values
