"""Where the master unzips FMUs: a temporary folder per FMU file and process, named
``cosim_fmu_<pid>_…`` so that the folders a crashed run left behind can be told from those of
runs still alive, and removed by the next run (docs/reliability.md)."""
from __future__ import annotations

import os
from typing import List, Optional

from .util import pid_alive

FOLDER_PREFIX = "cosim_fmu_"


def clean_stale_folders(tmp: Optional[str] = None) -> List[str]:
    """Delete the unzipped-FMU folders that runs which crashed left in the temp folder (their
    name holds the pid of the process that made them, no longer alive); return their paths."""
    import re
    import shutil
    import tempfile
    tmp = tmp or tempfile.gettempdir()
    gone = []
    try:
        names = os.listdir(tmp)
    except OSError:
        return gone
    for n in names:
        m = re.match(re.escape(FOLDER_PREFIX) + r"(\d+)_", n)
        if m and int(m.group(1)) != os.getpid() and not pid_alive(int(m.group(1))):
            p = os.path.join(tmp, n)
            shutil.rmtree(p, ignore_errors=True)
            gone.append(p)
    return gone


def unzip(source: str) -> str:
    """Extract the .fmu ``source`` into a new folder of this process; return the folder (removed
    again if the extraction fails)."""
    import shutil
    import tempfile
    import zipfile
    d = tempfile.mkdtemp(prefix=f"{FOLDER_PREFIX}{os.getpid()}_")
    try:
        with zipfile.ZipFile(source) as zf:
            zf.extractall(d)          # names were checked by check_system (zip_problems)
    except BaseException:
        shutil.rmtree(d, ignore_errors=True)
        raise
    return d
