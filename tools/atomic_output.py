"""Whole-or-nothing output files for the tools' scripts (the C++ side's io/atomic_file.hpp).

Each output is written to a temporary name beside its target and renamed over it, so a reader
never sees a half-written file and a failure leaves the previous file (or none) in place.
"""

import os


def replace_atomically(path, write):
    """Calls write(tmp) for a temporary path beside `path`, then renames it over `path`."""
    tmp = f"{path}.{os.getpid()}.tmp"
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_text(path, text):
    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)
    replace_atomically(path, write)
