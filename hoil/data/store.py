"""Datasets on disk: Minari (HDF5) datasets, compressed, with a manifest that vouches for them.

A dataset folder is a Minari dataset (``data/metadata.json`` and
``data/main_data.hdf5``, written by ``minari.create_dataset_from_buffers``) plus
``hoil.json``, the manifest: what the dataset is (split, kind, policy, seed,
episodes), its Minari id and the SHA-256 of its files. The folder is
``<root>/<dataset id>``, as in Minari's own store, so with ``MINARI_DATASETS_PATH``
set to the root ``minari.list_local_datasets()`` lists the datasets and
``minari.load_dataset(id)`` loads one.

Two things are done beyond Minari's writer, both invisible to Minari's reader:

- the HDF5 arrays are rewritten gzip-compressed (h5py decompresses on read;
  Minari's own image option is lossy JPEG, which would make the stored frames
  differ from the frames the oracle reveals), without HDF5's object timestamps,
  so the same seed gives the same bytes;
- the folder is built under a temporary name and renamed into place, so a crash
  never leaves a half-written dataset where a reader would take it for whole.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hoil.data.collect import Episode
from hoil.errors import HoilError
from hoil.io import atomic_write_text

MANIFEST = "hoil.json"
NAMESPACE_FILE = "namespace_metadata.json"
"""What marks a Minari namespace folder (``minari.list_local_namespaces``)."""
FORMAT = "hoil-dataset/1"
_DATA_FILE = Path("data") / "main_data.hdf5"
_METADATA_FILE = Path("data") / "metadata.json"
DATA_FILES = (_DATA_FILE.as_posix(), _METADATA_FILE.as_posix())
"""The files a dataset folder holds beside the manifest, each checksummed in it."""


@contextlib.contextmanager
def _minari_root(root: Path) -> Iterator[None]:
    """Point Minari's writer at ``root`` (it only reads this variable)."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _buffers(episodes: Sequence[Episode], single_view: str | None) -> list[Any]:
    from minari.data_collector import EpisodeBuffer

    buffers = []
    for i, episode in enumerate(episodes):
        views = {name: np.stack(obs) for name, obs in episode.views.items()}
        buffers.append(
            EpisodeBuffer(
                id=i,
                seed=episode.seed,
                observations=views[single_view] if single_view else views,
                actions=np.stack(episode.actions),
                rewards=list(episode.rewards),
                terminations=list(episode.terminations),
                truncations=list(episode.truncations),
            )
        )
    return buffers


def _recompress(source: Path, target: Path) -> None:
    """Copy an HDF5 file with every array gzip-compressed and no timestamps."""
    import h5py

    def copy(src: Any, dst: Any) -> None:
        for key, value in src.attrs.items():
            dst.attrs[key] = value
        for name, item in src.items():
            if isinstance(item, h5py.Group):
                copy(item, dst.create_group(name, track_order=True))
            elif item.shape == ():
                dst.create_dataset(name, data=item[()], track_times=False)
            else:
                out = dst.create_dataset(
                    name,
                    data=item[()],
                    compression="gzip",
                    compression_opts=4,
                    shuffle=True,
                    chunks=True,
                    maxshape=item.maxshape,
                    track_times=False,
                )
                for key, value in item.attrs.items():
                    out.attrs[key] = value

    with h5py.File(source, "r") as src, h5py.File(target, "w", track_order=True) as dst:
        copy(src, dst)


def dataset_folder(root: Path, dataset_id: str) -> Path:
    """The folder of ``dataset_id`` under a Minari root; one-line error for an id
    Minari's parser refuses (``[namespace/]name-vN``: with a version, without dots)."""
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        _, _, version = parse_dataset_id(dataset_id)
    except (ValueError, TypeError):
        version = None
    if version is None:
        raise HoilError(f"{dataset_id!r} is not a Minari dataset id ([namespace/]name-vN)")
    return Path(root) / dataset_id


def _finish_metadata(data: Path, references: tuple[float, float] | None) -> None:
    """Record the size after compression and the reference scores in Minari's metadata.

    The scores are set here rather than through ``create_dataset_from_buffers``: its
    writer keeps explicit scores only when it knows an evaluation env (a user's
    split file has none), and then builds that env just to learn it needs none.
    """
    from minari.dataset.minari_storage import MinariStorage

    storage = MinariStorage.read(data)
    update: dict[str, Any] = {"dataset_size": storage.get_size()}
    if references is not None:
        update["ref_min_score"], update["ref_max_score"] = references
    storage.update_metadata(update)


def _adopt_namespaces(build_root: Path, root: Path) -> None:
    """Give ``root`` the namespace files Minari's writer made in the build root, keeping
    any already there: ``minari.list_local_namespaces`` finds namespaces by them."""
    for made in sorted(build_root.rglob(NAMESPACE_FILE)):
        target = root / made.relative_to(build_root)
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(made, target)


def write_dataset(
    root: Path,
    dataset_id: str,
    episodes: Sequence[Episode],
    observation_space: gym.Space,
    action_space: gym.Space,
    manifest: dict[str, Any],
    single_view: str | None,
    description: str,
    env_id: str | None = None,
    references: tuple[float, float] | None = None,
) -> Path:
    """Write ``episodes`` as the Minari dataset ``dataset_id`` under the Minari root
    ``root`` (replacing a previous one); returns its folder, ``root/dataset_id``.

    ``single_view``: store that view's observations as a plain array (the
    demonstrations); ``None`` stores all recorded views as a dict (evolving data).
    ``env_id``: a registered id Minari records (``recover_environment``).
    ``references``: ``(random, expert)`` returns, Minari's ``ref_min_score`` and
    ``ref_max_score`` (``minari.get_normalized_score``).
    """
    import minari

    folder = dataset_folder(root, dataset_id)
    folder.parent.mkdir(parents=True, exist_ok=True)
    # Hidden, so neither Minari's listing nor a reader takes the build for a dataset.
    with tempfile.TemporaryDirectory(prefix=".build-", dir=folder.parent) as tmp:
        build_root = Path(tmp)
        with _minari_root(build_root), warnings.catch_warnings():
            # Minari nags about the optional metadata (permalink, e-mail); the
            # manifest carries hoil's provenance instead.
            warnings.simplefilter("ignore", UserWarning)
            minari.create_dataset_from_buffers(
                dataset_id=dataset_id,
                buffer=_buffers(episodes, single_view),
                env=gym.spec(env_id) if env_id else None,
                observation_space=observation_space,
                action_space=action_space,
                algorithm_name=manifest["policy"]["description"],
                author="hoil",
                description=description,
                data_format="hdf5",
                jpeg_encoding=False,
            )
        built = build_root / dataset_id
        raw = built / _DATA_FILE
        packed = raw.with_suffix(".packed")
        _recompress(raw, packed)
        os.replace(packed, raw)
        _finish_metadata(built / _DATA_FILE.parent, references)
        files = {name: sha256(built / name) for name in DATA_FILES}
        record = {"format": FORMAT, **manifest, "minari_id": dataset_id, "files": files}
        atomic_write_text(built / MANIFEST, json.dumps(record, indent=2, sort_keys=True))
        _adopt_namespaces(build_root, Path(root))
        if folder.exists():  # replacing: move the old one aside first, then drop it
            stale = build_root / "stale"
            os.replace(folder, stale)
        os.replace(built, folder)
    return folder


def read_manifest(folder: Path) -> dict[str, Any]:
    """The manifest of a dataset folder; one-line errors for a missing or bad one."""
    path = Path(folder) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise HoilError(f"{folder}: not a hoil dataset (no {MANIFEST})") from None
    except (OSError, ValueError) as err:
        raise HoilError(f"{path}: corrupt manifest ({err})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise HoilError(f"{path}: not a {FORMAT} manifest")
    return manifest


def verify_files(folder: Path, manifest: dict[str, Any]) -> None:
    """Check the data files against the manifest's SHA-256 (catches truncation and bit
    rot): the manifest must list exactly the files a dataset holds (:data:`DATA_FILES`),
    the folder's ``data/`` must hold no others, and every one must match its checksum."""
    folder = Path(folder)
    regenerate = "delete the folder (or pass --force) to regenerate it"
    files = manifest.get("files")
    if not isinstance(files, dict):
        raise HoilError(
            f"{folder / MANIFEST}: corrupt manifest: 'files' must map each data file to its "
            f"SHA-256, got {json.dumps(files)[:60]}; {regenerate}"
        )
    for name in DATA_FILES:
        if name not in files:
            raise HoilError(
                f"{folder / MANIFEST}: corrupt manifest: no checksum of {name}; {regenerate}"
            )
    for name, digest in files.items():
        if name not in DATA_FILES:
            raise HoilError(
                f"{folder / MANIFEST}: corrupt manifest: lists {name!r}, which is no file "
                f"of a hoil dataset ({', '.join(DATA_FILES)}); {regenerate}"
            )
        if not (isinstance(digest, str) and re.fullmatch(r"[0-9a-f]{64}", digest)):
            raise HoilError(
                f"{folder / MANIFEST}: corrupt manifest: the checksum of {name} is not a "
                f"SHA-256 hex digest ({json.dumps(digest)[:60]}); {regenerate}"
            )
    data = folder / _DATA_FILE.parent
    if data.is_dir():
        for path in sorted(data.rglob("*")):
            name = path.relative_to(folder).as_posix()
            if name not in DATA_FILES and not path.is_dir():
                raise HoilError(
                    f"{folder}: corrupt dataset: {name} is not in the manifest; {regenerate}"
                )
    for name, digest in files.items():
        path = folder / name
        if not path.is_file():
            raise HoilError(f"{folder}: corrupt dataset: {name} is missing; {regenerate}")
        if sha256(path) != digest:
            raise HoilError(
                f"{folder}: corrupt dataset: {name} does not match its checksum; {regenerate}"
            )


def read_episodes(folder: Path) -> list[Any]:
    """The episodes of a (verified) dataset folder, through Minari's reader."""
    import minari

    try:
        dataset = minari.MinariDataset(Path(folder) / "data")
        return list(dataset.iterate_episodes())
    except Exception as err:  # h5py / Minari raise many kinds on a damaged file
        raise HoilError(f"{folder}: unreadable dataset ({type(err).__name__}: {err})") from None
