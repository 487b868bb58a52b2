"""The failure videos a report shows: the files ``apf-mj sweep --video-failures K`` rendered
into ``OUT/videos/`` (:func:`apf_mj.runs.sweep_failure_videos`, named by
:func:`apf_mj.runs.failure_video_name`: ``episodeE_variantV_LABEL_startS.mp4``), each with its
row's variant and outcome. Only regular, non-empty files are listed, never through a link (a
``videos`` folder that is a link is not read)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np

from ..sweep.table import Table

__all__ = ["MAX_VIDEOS", "Video", "failure_videos"]

#: At most this many videos are shown (the rest are counted).
MAX_VIDEOS = 50
_NAME = re.compile(r"episode(\d+)_variant(\d+)_(.+)_start(\d+)\.mp4")


@dataclass(frozen=True)
class Video:
    """A failure video: its link relative to the results folder (URL-quoted) and its row."""

    href: str
    episode: int
    variant: int
    start: int
    label: str  # the variant's label (the row's; else the file name's LABEL)
    outcome: str  # the row's outcome ("" when the folder has no such row)


def _row(table: Table, e: int, v: int, s: int) -> tuple[str, str] | None:
    """(label, outcome) of the row (episode e, variant v, start s), or None."""
    c = table.columns()
    hit = np.flatnonzero((c["episode"] == e) & (c["variant"] == v) & (c["start"] == s))
    if not len(hit):
        return None
    i = hit[-1]
    return table.labels[int(c["group"][i])], table.outcomes[int(c["outcome"][i])]


def failure_videos(out: Path, table: Table) -> tuple[list[Video], int]:
    """The videos in ``out/videos`` by (episode, variant, start), at most :data:`MAX_VIDEOS`,
    and how many more there are."""
    folder = Path(out) / "videos"
    if folder.is_symlink() or not folder.is_dir():
        return [], 0
    found = []
    try:
        entries = sorted(folder.iterdir())
    except OSError:
        return [], 0
    for p in entries:
        m = _NAME.fullmatch(p.name)
        if m is None or p.is_symlink() or not p.is_file() or p.stat().st_size == 0:
            continue
        e, v, s = int(m[1]), int(m[2]), int(m[4])
        label, outcome = _row(table, e, v, s) or (m[3], "")
        found.append(Video(f"videos/{quote(p.name)}", e, v, s, label, outcome))
    found.sort(key=lambda x: (x.episode, x.variant, x.start))
    return found[:MAX_VIDEOS], max(0, len(found) - MAX_VIDEOS)
