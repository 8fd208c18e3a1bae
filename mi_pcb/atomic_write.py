"""Files written atomically: to a temporary name in the target's folder, then renamed.

A failure (a bad format, a full disk, an interrupted render) leaves the old file as it
was and no partial or 0-byte file behind; two processes writing one path never leave a
mix of both.
"""

import csv
import io
import os
import tempfile
from contextlib import contextmanager


def _umask():
    """The process's file-creation mask (read by setting it, then set back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path):
    """Yields a temporary path beside `path` with the same extension (writers that pick
    the format from the name still see it); renames it onto `path` when the block ends
    without an exception, removes it otherwise."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    stem, ext = os.path.splitext(os.path.basename(path))
    fd, tmp = tempfile.mkstemp(prefix=f'.{stem}.', suffix=f'.partial{ext}', dir=folder)
    os.close(fd)
    try:
        yield tmp
        if not os.path.exists(tmp) or os.path.getsize(tmp) == 0:
            raise OSError(f"mi_pcb: nothing was written for '{path}'")
        # The permissions a plain open() would give (mkstemp's are the owner's only).
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path, text):
    """Writes `text` to `path` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, 'w', newline='') as f:
            f.write(text)


def write_csv(path, columns, rows):
    """Writes dict `rows` under a header of `columns` to `path` atomically."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns)
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row.get(k) for k in columns})
    write_text(path, text.getvalue())
