"""Animations, §5 and Plate 3: the animation file (:mod:`.keys`), frames interpolated
between its keys (:mod:`.interpolate`), free hair simulated over time (:mod:`.dynamics`),
many frames rendered in parallel with a manifest that lets a run resume (:mod:`.frames`,
on a process pool or Dask), and frames assembled into a video (:mod:`.video`).
"""
