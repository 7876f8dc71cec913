"""Pre-shared key files: 32 random bytes written as 64 hex digits, readable by their owner only."""

from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path

from exo_hri_bench.device.wire import KEY_BYTES

_MAX_BYTES = 1024  # a key file is 65 bytes; anything past this is not one


#: The key file ``device keygen`` writes when told no path: in :func:`key_dir`.
DEFAULT_KEY_NAME = "indego.key"


def key_dir() -> Path:
    """The per-user folder for key files: ``$XDG_CONFIG_HOME/exo-hri-bench``, else
    ``~/.config/exo-hri-bench`` (the XDG Base Directory default), outside any project's work tree."""
    base = os.environ.get("XDG_CONFIG_HOME")
    if not base or not os.path.isabs(base):  # the XDG spec ignores a relative value
        try:
            base = str(Path.home() / ".config")
        except RuntimeError as exc:
            raise ValueError(f"no per-user configuration folder (set XDG_CONFIG_HOME or HOME, or pass --out): {exc}") \
                from None
    return Path(base) / "exo-hri-bench"


def git_work_tree(path: str | Path) -> Path | None:
    """The git work tree ``path`` would lie in (the nearest folder above it holding ``.git``), or None."""
    here = Path(os.path.abspath(path)).parent
    for folder in (here, *here.parents):
        if (folder / ".git").exists():
            return folder
    return None


def write_key(path: str | Path | None = None, *, allow_in_work_tree: bool = False) -> Path:
    """A fresh key in a new file ``path`` (default: :data:`DEFAULT_KEY_NAME` in :func:`key_dir`),
    mode 0600, its missing folders made 0700; an existing file is never overwritten. A path inside
    a git work tree is refused (a key committed by mistake is a key published) unless
    ``allow_in_work_tree``."""
    path = key_dir() / DEFAULT_KEY_NAME if path is None else Path(path)
    tree = git_work_tree(path)
    if tree is not None and not allow_in_work_tree:
        raise ValueError(f"{path}: inside the git work tree {tree}; a key there can be committed by mistake. Write "
                         f"it elsewhere (the default: {key_dir() / DEFAULT_KEY_NAME}) or allow it explicitly")
    if str(path.parent) not in ("", "."):
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(KEY_BYTES) + "\n")
    return path


def read_key(path: str | Path) -> bytes:
    """The key in ``path``: 64 hex digits (whitespace around them ignored). Raises ValueError naming
    the file if it is missing, not a regular file (a FIFO, a device such as /dev/zero: refused before
    anything is read, so nothing blocks or grows), too large, unreadable, not hex, the wrong length,
    or readable by others."""
    path = Path(path)
    try:
        st = path.stat()
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(f"{path}: not a regular file (a key file is a plain file of {2 * KEY_BYTES} hex digits)")
        if st.st_size > _MAX_BYTES:
            raise ValueError(f"{path}: too large for a key file (a key is {2 * KEY_BYTES} hex digits)")
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):  # (swapped between the checks)
                raise ValueError(f"{path}: not a regular file")
            raw = f.read(_MAX_BYTES + 1)
        if len(raw) > _MAX_BYTES:
            raise ValueError(f"{path}: too large for a key file (a key is {2 * KEY_BYTES} hex digits)")
        text = raw.decode("ascii").strip()
        mode = st.st_mode
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the key file ({exc})") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ValueError(f"{path}: a key file must be readable by its owner only (chmod 600 {path})")
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"{path}: a key file holds {2 * KEY_BYTES} hex digits") from None
    if len(key) != KEY_BYTES:
        raise ValueError(f"{path}: a key is {KEY_BYTES} bytes ({2 * KEY_BYTES} hex digits); this one has {len(key)}")
    return key
