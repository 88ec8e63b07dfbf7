"""Scoring a labelled dataset with a backend: the score table calibration works on."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .backend import Backend
from .calibration import ScoreTable
from .frames import Sample


def score_samples(backend: Backend, samples: Sequence[Sample]) -> ScoreTable:
    """One row per sample, one column per prop (task order). A prop whose camera frame or truth
    is missing from a sample is unlabelled (-1) there and does not count."""
    props = backend.props
    s = np.zeros((len(samples), len(props)), np.float64)
    y = np.full((len(samples), len(props)), -1, np.int8)
    for i, smp in enumerate(samples):
        for cam in backend.cameras:
            if cam not in smp.frames:
                continue
            got = backend.score(cam, smp.frames[cam]).scores
            for p, v in got.items():
                j = props.index(p)
                s[i, j] = v
                if p in smp.truth:
                    y[i, j] = 1 if smp.truth[p] else 0
    return ScoreTable(tuple(props), s, y)
