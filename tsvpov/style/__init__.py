"""The hairstyle file: TOML in, checked, out as frozen dataclasses (:mod:`.hairstyle`) —
patches with their shells, combs and hair counts, the look of the strands, the camera,
lights and render settings. Every later stage takes a
:class:`~.hairstyle.Hairstyle` and never the file.
"""
