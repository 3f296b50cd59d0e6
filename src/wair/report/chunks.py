"""The finished chunks of a Monte Carlo study, in Parquet, kept until the study is done (``ChunkStore``).

A study writing into OUT (``wair.report.folder.OutputDir``: locked, replaced atomically at the
end) keeps each finished chunk (``wair.sim.montecarlo``) in ``.NAME.wair-runs`` beside OUT, NAME
being OUT's name, as ``chunk-K.parquet`` (runs K * chunk_runs onwards), with ``study.json``
naming the study they belong to: its resolved spec, seed, plant, controller and wair's version.
Each file is written whole or not at all (a temporary file, flushed to disk, renamed into
place), so a study killed at any moment leaves only complete chunks, and the same command
(any number of runs, any workers) resumes from them. A study that is not the folder's
(another spec, seed, plant, controller or wair) discards them first, saying so. Once OUT holds
the study's results the folder is removed.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

#: Arrow types of the study's column types (``wair.sim.montecarlo.columns``).
_TYPES = {"int": "int64", "float": "float64", "bool": "bool_", "str": "string"}


def schema(columns: dict[str, str]):
    """The Arrow schema of a study's rows."""
    import pyarrow as pa

    return pa.schema([(name, getattr(pa, _TYPES[kind])()) for name, kind in columns.items()])


def write_parquet(path: Path, table) -> Path:
    """Write an Arrow ``table`` to ``path`` as Parquet, whole or not at all (temporary file,
    fsync, rename)."""
    import pyarrow.parquet as pq

    part = path.with_name(path.name + ".part")
    pq.write_table(table, part)
    fd = os.open(part, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(part, path)
    return path


class ChunkStore:
    """The chunk folder of the study ``identity`` (JSON-ready) writing into ``out`` (the real
    folder: ``OutputDir.target``), with rows of ``columns`` (name -> type). ``open`` under the
    output folder's lock, before the study; ``remove`` after its results are committed."""

    def __init__(self, out: Path, identity: dict, columns: dict[str, str]) -> None:
        self.path = out.parent / f".{out.name}.wair-runs"
        self.identity = json.loads(json.dumps(identity))  # the form it has when read back
        self.schema = schema(columns)

    def open(self, prog: str = "wair") -> None:
        """Make the folder for this study, discarding the chunks of another study (with a line on
        stderr saying how many runs that drops)."""
        marker = self.path / "study.json"
        if self.path.exists():
            try:
                same = json.loads(marker.read_text(encoding="utf-8")) == self.identity
            except (OSError, ValueError):
                same = False
            if same:
                return
            dropped = len(list(self.path.glob("chunk-*.parquet")))
            if dropped:
                print(
                    f"{prog}: discarding {dropped} finished chunks of another study in {self.path}",
                    file=sys.stderr,
                )
            shutil.rmtree(self.path)
        self.path.mkdir()
        part = marker.with_name(marker.name + ".part")
        part.write_text(json.dumps(self.identity, indent=1) + "\n", encoding="utf-8")
        os.replace(part, marker)

    def _file(self, k: int) -> Path:
        return self.path / f"chunk-{k:06d}.parquet"

    def done(self, sizes: list[int]) -> set[int]:
        """The chunks ``k`` whose file holds ``sizes[k]`` rows of this study's columns."""
        import pyarrow.parquet as pq

        out = set()
        for k, size in enumerate(sizes):
            path = self._file(k)
            if not path.exists():
                continue
            try:
                meta = pq.read_metadata(path)
                if meta.num_rows == size and meta.schema.to_arrow_schema().equals(self.schema):
                    out.add(k)
            except (OSError, ValueError):  # not Parquet: computed again, then replaced
                continue
        return out

    def write(self, k: int, rows: list[dict]) -> Path:
        """Write chunk ``k``'s rows."""
        import pyarrow as pa

        return write_parquet(self._file(k), pa.Table.from_pylist(rows, schema=self.schema))

    def table(self, count: int):
        """The Arrow table of chunks 0 .. ``count`` - 1, in run order."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        return pa.concat_tables([pq.read_table(self._file(k), schema=self.schema) for k in range(count)])

    def remove(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)
