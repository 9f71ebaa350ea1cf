"""Where a bag's storage files are: a bag directory (``metadata.yaml`` and the files it lists,
else the directory's ``.mcap`` or ``.db3`` files in index order) or one ``.mcap`` file."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from .errors import BagError
from .metadata import METADATA_FILE, BagInfo

_INDEX_SUFFIX = re.compile(r"_(\d+)\.(mcap|db3)$")


def index_key(path: Path) -> tuple[int, str]:
    """Sort key of a storage file: its index (``<bag>_<n>.mcap``), then its name."""
    match = _INDEX_SUFFIX.search(path.name)
    return (int(match.group(1)) if match else -1, path.name)


def missing_split_files(files: list[Path]) -> list[str]:
    """The names of the files a split bag lacks: its files are ``<name>_<n>.mcap``, numbered
    from 0 without gaps (the recorder starts the next one on each split), so a number below
    the highest one present that is not there is a file that was lost."""
    numbers: dict[str, set[int]] = {}
    for path in files:
        match = _INDEX_SUFFIX.search(path.name)
        if match and match.group(2) == "mcap":
            numbers.setdefault(path.name[: match.start()], set()).add(int(match.group(1)))
    if len(numbers) != 1:
        return []  # not one series of split files
    ((prefix, present),) = numbers.items()
    return [f"{prefix}_{n}.mcap" for n in range(max(present)) if n not in present]


def read_bag_info(directory: Path) -> tuple[BagInfo | None, str | None]:
    """``metadata.yaml`` of a bag directory: (info, None), or (None, why it cannot be used)."""
    try:
        return BagInfo.read(directory), None
    except (OSError, UnicodeDecodeError) as error:
        return None, f"its {METADATA_FILE} cannot be read ({type(error).__name__}: {error})"
    except yaml.YAMLError as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        return None, f"its {METADATA_FILE} is not valid YAML ({first})"
    except (ValueError, KeyError, TypeError, AttributeError, IndexError) as error:
        detail = (
            f"missing key {error}"
            if isinstance(error, KeyError)
            else str(error) or type(error).__name__
        )
        return None, f"its {METADATA_FILE} is not a rosbag2 metadata document ({detail})"


def _listed_files(path: Path, info: BagInfo) -> list[Path] | str:
    files = []
    for name in info.relative_file_paths:
        if not isinstance(name, str) or not name or "\0" in name:
            return f"its {METADATA_FILE} lists a file name that is not a path: {name!r}"
        files.append(path / Path(name).name if not (path / name).exists() else path / name)
    return files


def bag_storage(
    path: str | Path, notes: list[str] | None = None
) -> tuple[Path, list[Path], BagInfo | None, str]:
    """(bag directory, storage files in order, metadata or None, storage id).

    ``notes`` collects warnings (an unusable ``metadata.yaml``: the directory's
    ``.mcap`` files are read instead).

    Raises:
        BagError: nothing that looks like a bag at ``path``.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path} is not an .mcap file or a bag directory")
        return path.parent, [path], None, "mcap"
    if not path.is_dir():
        raise BagError(f"no bag at {path} (no such file or directory)")
    info: BagInfo | None = None
    if (path / METADATA_FILE).is_file():
        info, problem = read_bag_info(path)
        listed = _listed_files(path, info) if info is not None else []
        if isinstance(listed, str):
            info, problem = None, listed
        if info is not None and isinstance(listed, list):
            missing = [str(f) for f in listed if not f.exists()]
            if missing:
                raise BagError(
                    f"bag {path}: metadata.yaml lists files that are missing: {', '.join(missing)}"
                )
            storage = info.storage_identifier or "mcap"
            if storage not in ("mcap", "sqlite3"):
                raise BagError(
                    f"bag {path}: metadata.yaml names storage {storage!r} (mcap and sqlite3 are "
                    "read)"
                )
            return path, listed, info, storage
        if notes is not None:
            notes.append(
                f"bag {path}: {problem}; it is ignored and the directory's .mcap files are read"
            )
    mcaps = sorted(path.glob("*.mcap"), key=index_key)
    if mcaps:
        return path, mcaps, None, "mcap"
    db3 = sorted(path.glob("*.db3"), key=index_key)
    if db3:
        return path, db3, None, "sqlite3"
    raise BagError(f"{path} is not a bag: no {METADATA_FILE} and no .mcap files in it")
