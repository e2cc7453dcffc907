"""The paper's model, §2–§4.2, NumPy only: the thin shell volume over a reference surface
(:mod:`.shell`, §2; :mod:`.hug` lifts a patch's interior off the head), the initial hair
(:mod:`.particles`, §3), the virtual comb (:mod:`.comb`, §3.1–3.4), strands rebuilt through
the particles (:mod:`.reconstruct`, §4.1), the probabilistic shadow (:mod:`.shadow`, §4.2),
roots moved onto the scalp (:mod:`.rooting`) and strands that differ (:mod:`.variation`).
:func:`.build.build` runs it end to end on a hairstyle and hands on a
:class:`~.build.Groom`: world-space strands with their shadow, radius and base colours.
:mod:`.metrics` measures a groom.
"""
