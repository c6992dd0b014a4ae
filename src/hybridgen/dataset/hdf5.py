"""robomimic HDF5 files: crash-safe incremental writing, reading, and the file contract.

Contract (what :func:`validate` checks)::

    data                      attrs: total (int), env_args (JSON: env_name, env_kwargs, type)
    data/demo_<i>             attrs: num_samples (int), model_file (MJCF XML)
        actions   (T, 7)      states (T, n)    rewards (T,)    dones (T,)   (rewards/dones: optional for
                                                 robomimic; MimicGen's generated files lack them)
        obs/robot0_eef_pos (T, 3)  obs/robot0_eef_quat (T, 4)  obs/robot0_gripper_qpos (T, 2)  obs/object (T, k)
        obs/<camera>_image (T, H, W, 3) uint8           (when images were asked for)
        datagen_info/eef_pose (T, 4, 4)  target_pose (T, 4, 4)  gripper_action (T, 1)
        datagen_info/object_poses/<name> (T, 4, 4)  datagen_info/subtask_term_signals/<sig> (T,)
        datagen_info/pose_labels (T,) S1 'D'/'R'         (after analysis)
        src_demo_inds (k,)                               (generated demos: source demo per subtask)
    mask/train, mask/valid    demo names (bytes)

Writing appends each demo to ``<out>`` in place as one transaction with an undo log
(``<out>.undo``, see :class:`DatasetWriter`): the file exists (valid, 0 demos) from the
writer's first moment, a run killed at any moment leaves exactly the committed demos, and an
append costs what it writes, not the size of the file.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import struct
import zlib
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import h5py
import numpy as np

from ..errors import DatasetError
from .record import Episode

REQUIRED_DEMO_KEYS = ("actions", "states", "rewards", "dones")
REQUIRED_OBS_KEYS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "object")
REQUIRED_DATAGEN_KEYS = ("eef_pose", "target_pose", "gripper_action", "object_poses", "subtask_term_signals")
_COMPRESS = {"compression": "lzf"}


def _demo_key(i: int) -> str:
    return f"demo_{i}"


def _demo_index(name: str) -> int:
    return int(name.split("_")[1])


def write_episode(group: h5py.Group, ep: Episode) -> None:
    """Write one episode's arrays and attributes into an (empty) ``demo_i`` group."""
    for path, arr in ep.arrays().items():
        big = arr.ndim >= 2 and arr.size > 256
        group.create_dataset(path, data=arr, **(_COMPRESS if big else {}))
    group.attrs["num_samples"] = len(ep)
    group.attrs["model_file"] = ep.model_xml
    for k, v in ep.attrs.items():
        group.attrs[k] = v


# ---------------------------------------------------------------------------------------- writing
# A demo is appended to ``<out>`` in place, as one transaction. HDF5 writes new objects past the
# end of the file but also rewrites a little of its existing metadata (the group's link index,
# the superblock, ``data.attrs['total']``, the masks). Every write below the length the file had
# when the transaction began first saves the bytes it covers to ``<out>.undo``; deleting that log
# is the commit. A writer that finds a log rolls the file back (saved bytes put back newest
# first, the file cut to its old length); a reader that finds one reads the rolled-back view
# without touching the file. So a run killed at any moment leaves the committed demos and
# nothing else, and each append costs what it writes, not what the file already holds.

_UNDO_MAGIC = b"HGUNDO01"
_UNDO_HEAD = struct.Struct("<8sQ")  # magic, file length at the start of the transaction
_UNDO_REC = struct.Struct("<QQI")  # offset, length, crc32 of the saved bytes
# test hook: "C:W" SIGKILLs this process right after the W-th write of its C-th transaction
_KILL_ENV = "HYBRIDGEN_TEST_KILL_IN_COMMIT"
_transactions = 0


def undo_path(path: str | os.PathLike) -> Path:
    return Path(str(path) + ".undo")


def _read_undo(path: Path) -> tuple[int, list[tuple[int, bytes]]] | None:
    """(old length, saved ranges in write order) of a complete header; torn records end the list."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return None
    if len(raw) < _UNDO_HEAD.size:
        return None
    magic, size0 = _UNDO_HEAD.unpack_from(raw)
    if magic != _UNDO_MAGIC:
        return None
    recs, pos = [], _UNDO_HEAD.size
    while pos + _UNDO_REC.size <= len(raw):
        off, n, crc = _UNDO_REC.unpack_from(raw, pos)
        body = raw[pos + _UNDO_REC.size: pos + _UNDO_REC.size + n]
        if len(body) != n or zlib.crc32(body) != crc:
            break  # written before its main-file write, so that write never happened
        recs.append((off, body))
        pos += _UNDO_REC.size + n
    return size0, recs


def _roll_back(path: Path) -> None:
    """Undo an interrupted transaction in place (writers only)."""
    log = undo_path(path)
    undo = _read_undo(log)
    if undo is not None:
        size0, recs = undo
        fd = os.open(path, os.O_RDWR)
        try:
            for off, body in reversed(recs):
                os.pwrite(fd, body, off)
            os.ftruncate(fd, size0)
            os.fsync(fd)
        finally:
            os.close(fd)
    log.unlink(missing_ok=True)


class _FileView(io.RawIOBase):
    """A file as h5py's ``fileobj`` driver reads and writes it; optionally journaling or rolled back."""

    def __init__(self, path: Path, journal: Path | None = None, undo=None):
        super().__init__()
        self._fd = os.open(path, os.O_RDWR if journal else os.O_RDONLY)
        self._pos = 0
        self._undo = undo  # read-only rolled-back view: (old length, records)
        self._size0 = os.fstat(self._fd).st_size
        self._log = None
        self._writes = 0
        self._kill_at = None
        if journal is not None:
            global _transactions
            _transactions += 1
            spec = os.environ.get(_KILL_ENV, "")
            if spec:
                c, w = (int(x) for x in spec.split(":"))
                self._kill_at = w if c == _transactions else None
            tmp = journal.with_name(journal.name + ".tmp")
            with open(tmp, "wb") as fh:
                fh.write(_UNDO_HEAD.pack(_UNDO_MAGIC, self._size0))
            os.replace(tmp, journal)  # whole header or no log
            self._log = os.open(journal, os.O_WRONLY | os.O_APPEND)

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return self._log is not None

    def seekable(self) -> bool:
        return True

    def seek(self, pos: int, whence: int = 0) -> int:
        end = self._undo[0] if self._undo else os.fstat(self._fd).st_size
        self._pos = pos if whence == 0 else self._pos + pos if whence == 1 else end + pos
        return self._pos

    def tell(self) -> int:
        return self._pos

    def readinto(self, b) -> int:
        n = len(b)
        if self._undo is not None:
            n = max(0, min(n, self._undo[0] - self._pos))
        data = os.pread(self._fd, n, self._pos)
        if self._undo is not None:
            buf = bytearray(data)
            for off, body in reversed(self._undo[1]):  # the oldest saved bytes win
                lo, hi = max(off, self._pos), min(off + len(body), self._pos + len(buf))
                if lo < hi:
                    buf[lo - self._pos: hi - self._pos] = body[lo - off: hi - off]
            data = bytes(buf)
        b[: len(data)] = data
        self._pos += len(data)
        return len(data)

    def _save(self, lo: int, hi: int) -> None:
        hi = min(hi, self._size0)
        if lo < hi:
            body = os.pread(self._fd, hi - lo, lo)
            os.write(self._log, _UNDO_REC.pack(lo, len(body), zlib.crc32(body)) + body)

    def write(self, b) -> int:
        data = bytes(b)
        self._save(self._pos, self._pos + len(data))
        os.pwrite(self._fd, data, self._pos)
        self._pos += len(data)
        self._writes += 1
        if self._kill_at is not None and self._writes >= self._kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        return len(data)

    def truncate(self, size: int | None = None) -> int:
        size = self._pos if size is None else size
        self._save(size, self._size0)
        os.ftruncate(self._fd, size)
        return size

    def flush(self) -> None:
        pass

    def commit(self) -> None:
        """Make the writes durable, then drop the undo log: the transaction's single commit point."""
        os.fsync(self._fd)
        os.close(self._log)
        self._log = None

    def close(self) -> None:
        if not self.closed:
            if self._log is not None:
                os.close(self._log)
            os.close(self._fd)
        super().close()


def _fsync_dir(path: Path) -> None:
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class DatasetWriter:
    """Append successful demos to a robomimic file; each :meth:`add` is one committed transaction.

    The file exists (valid, 0 demos) from the constructor on. An interrupted transaction is rolled
    back when the file is next opened for writing; readers (:func:`open_dataset`) see the rolled-back
    view meanwhile. ``merge_every`` is accepted for old callers and ignored: nothing is merged.
    """

    def __init__(self, path: str | os.PathLike, env_args: dict, merge_every: int = 10, valid_fraction: float = 0.1):
        self.path = Path(path)
        self.env_args = env_args
        self.valid_fraction = valid_fraction
        _roll_back(self.path)
        if not self.path.exists():
            self._create()
        with self._open_read() as f:
            if "data" not in f:
                raise DatasetError(f"{self.path}: no 'data' group; not a file this writer can append to")
            names = demo_names(f)
        self._next = _demo_index(names[-1]) + 1 if names else 0
        self._fold_legacy_journal()

    @property
    def total(self) -> int:
        return self._next

    def _create(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)  # `collect --out new/dir/src.hdf5` just works
        tmp = self.path.with_name(self.path.name + ".tmp")
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            data.attrs["total"] = 0
            data.attrs["env_args"] = json.dumps(self.env_args)
            _write_masks(f, [], self.valid_fraction)
        fd = os.open(tmp, os.O_RDONLY)
        os.fsync(fd)
        os.close(fd)
        os.replace(tmp, self.path)
        _fsync_dir(self.path)

    def _open_read(self) -> h5py.File:
        return h5py.File(self.path, "r")

    def _append(self, fill) -> int:
        """One transaction: ``fill(demo_group)`` writes a new ``demo_<next>``; totals and masks follow."""
        idx = self._next
        view = _FileView(self.path, journal=undo_path(self.path))
        try:
            with h5py.File(view, "r+") as f:
                data = f["data"]
                g = data.create_group(_demo_key(idx))
                fill(g)
                data.attrs["total"] = int(data.attrs.get("total", 0)) + int(g.attrs["num_samples"])
                if "env_args" not in data.attrs:
                    data.attrs["env_args"] = json.dumps(self.env_args)
                _write_masks(f, demo_names(f), self.valid_fraction)
            view.commit()
        finally:
            view.close()
        undo_path(self.path).unlink()
        _fsync_dir(self.path)
        self._next += 1
        return idx

    def add(self, ep: Episode) -> int:
        """Append one demo (committed when this returns); returns its index."""
        return self._append(lambda g: write_episode(g, ep))

    def _fold_legacy_journal(self) -> None:
        """Demos an older writer left in ``<out>.parts/`` are appended (in order), then the folder goes."""
        parts = Path(str(self.path) + ".parts")
        if not parts.is_dir():
            return
        for part in sorted(parts.glob("demo_*.h5"), key=lambda p: _demo_index(p.stem)):
            if _demo_index(part.stem) >= self._next:
                with h5py.File(part, "r") as src:
                    self._append(partial(_copy_group, src[next(iter(src.keys()))]))
        shutil.rmtree(parts, ignore_errors=True)

    def merge(self) -> None:
        """Nothing to do: every :meth:`add` is already in the file (kept for old callers)."""

    def close(self) -> None:
        """Every demo is already committed; a file with zero demos is still valid."""


def _write_masks(f: h5py.File, names: list[str], valid_fraction: float) -> None:
    """robomimic filter keys: the last ``valid_fraction`` of demos (at least one) validate.

    Resizable datasets rewritten in place (a few bytes per demo), so an append frees nothing.
    """
    n_valid = max(1, int(round(len(names) * valid_fraction))) if len(names) > 1 else 0
    split = {"train": names[: len(names) - n_valid], "valid": names[len(names) - n_valid:]}
    mask = f.require_group("mask")
    for key, members in split.items():
        arr = np.array(members, dtype=_MASK_DTYPE)
        ds = mask.get(key)
        if ds is not None and (ds.chunks is None or ds.dtype != _MASK_DTYPE):
            del mask[key]  # an older file's fixed-size mask: replaced once
            ds = None
        if ds is None:
            ds = mask.create_dataset(key, shape=(0,), maxshape=(None,), chunks=(1024,), dtype=_MASK_DTYPE)
        ds.resize((len(arr),))
        if len(arr):
            ds[:] = arr


_MASK_DTYPE = np.dtype("S32")


def _copy_group(src: h5py.Group, dst: h5py.Group) -> None:
    for k in src:
        src.copy(src[k], dst, name=k)
    for k, v in src.attrs.items():
        dst.attrs[k] = v


def write_dataset(path: str | os.PathLike, episodes: list[Episode], env_args: dict) -> None:
    """Write a whole file at once (atomic)."""
    if os.path.exists(path) and count_demos(path):
        raise DatasetError(f"{path}: refusing to overwrite a file that already holds {count_demos(path)} demos")
    writer = DatasetWriter(path, env_args)
    if writer.total:
        raise DatasetError(f"{path}: refusing to overwrite a file that already holds {writer.total} demos")
    for ep in episodes:
        writer.add(ep)
    writer.close()


def open_dataset(path: str | os.PathLike) -> h5py.File:
    """Open an HDF5 file read-only, or raise DatasetError naming it.

    A file whose append was interrupted (``<path>.undo`` present) is read as it was before that
    append, without modifying it (the next writer rolls it back on disk).
    """
    try:
        undo = _read_undo(undo_path(path))
        if undo is not None:
            return h5py.File(_FileView(Path(path), undo=undo), "r")
        return h5py.File(path, "r")
    except FileNotFoundError:
        raise DatasetError(f"{path}: no such file") from None
    except OSError as exc:
        raise DatasetError(f"{path}: not a readable HDF5 file ({exc})") from None


def count_demos(path: str | os.PathLike) -> int:
    with open_dataset(path) as f:
        return len(f["data"].keys()) if "data" in f else 0


def demo_names(f: h5py.File) -> list[str]:
    return sorted(f["data"].keys(), key=_demo_index)


@dataclass
class SourceDemo:
    """A source demonstration with its per-step record, as generation consumes it."""

    name: str
    actions: np.ndarray
    states: np.ndarray
    model_xml: str
    eef_pose: np.ndarray
    target_pose: np.ndarray
    gripper_action: np.ndarray
    object_poses: dict[str, np.ndarray]
    signals: dict[str, np.ndarray]
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.actions)

    @staticmethod
    def from_episode(ep: Episode, name: str) -> "SourceDemo":
        """A generated episode used directly as a source (as if written and read back)."""
        a = ep.arrays()
        dg = "datagen_info/"
        return SourceDemo(
            name=name,
            actions=a["actions"],
            states=a["states"],
            model_xml=ep.model_xml,
            eef_pose=a[dg + "eef_pose"],
            target_pose=a[dg + "target_pose"],
            gripper_action=a[dg + "gripper_action"],
            object_poses={k: a[f"{dg}object_poses/{k}"] for k in ep.object_poses},
            signals={k: a[f"{dg}subtask_term_signals/{k}"] for k in ep.signals},
            extra={k: np.asarray(v) for k, v in ep.extra.items()},
        )


def load_sources(path: str | os.PathLike) -> list[SourceDemo]:
    """Every demo of a file that has the per-step record (``hybridgen prepare`` adds it).

    Our files and MimicGen's (prepared sources and generated datasets) carry the same
    ``datagen_info``; MimicGen's lack ``rewards`` / ``dones``, which generation does not read.
    """
    with open_dataset(path) as f:
        if "data" not in f:
            raise DatasetError(f"{path}: no 'data' group (not a robomimic dataset)")
        out = [_source_demo(path, name, f["data"][name]) for name in demo_names(f)]
    if not out:
        raise DatasetError(f"{path}: holds no demos")
    return out


_SOURCE_HINT = "`hybridgen generate` and `analyze` read it; run `hybridgen prepare` on the file first to add it"


def _source_demo(path, name: str, g: h5py.Group) -> SourceDemo:
    """One demo's arrays as generation reads them, or DatasetError naming the key that is missing."""
    for key in ("actions", "states", "datagen_info", *(f"datagen_info/{k}" for k in REQUIRED_DATAGEN_KEYS)):
        if key not in g:
            raise DatasetError(f"{path}: data/{name}/{key}: missing; {_SOURCE_HINT}")
    dg = g["datagen_info"]
    n = len(g["actions"])
    extra = {k: dg[k][()] for k in dg.keys() if k not in REQUIRED_DATAGEN_KEYS and isinstance(dg[k], h5py.Dataset)}
    return SourceDemo(
        name=name,
        actions=g["actions"][()],
        states=g["states"][()],
        model_xml=_attr_str(g.attrs.get("model_file", "")),
        eef_pose=dg["eef_pose"][()],
        target_pose=dg["target_pose"][()],
        gripper_action=np.asarray(dg["gripper_action"][()], dtype=np.float64).reshape(n, -1),
        object_poses={k: dg["object_poses"][k][()] for k in dg["object_poses"]},
        # MimicGen stores a signal as ints or floats, (T,) or (T, 1); ours are (T,) int64
        signals={k: np.asarray(dg["subtask_term_signals"][k][()]).reshape(n).astype(np.int64)
                 for k in dg["subtask_term_signals"]},
        extra=extra,
    )


def read_env_args(path: str | os.PathLike) -> dict:
    with open_dataset(path) as f:
        try:
            return json.loads(_attr_str(f["data"].attrs["env_args"]))
        except KeyError:
            raise DatasetError(f"{path}: data has no 'env_args' attribute") from None
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{path}: data.attrs['env_args'] is not JSON ({exc})") from None


def _attr_str(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)
