"""Light on the strands, §4.3: Kajiya-Kay and fibre shading times the shadow
(:mod:`.shading`), and opacity shadow maps of the hair and head towards each light
(:mod:`.shadowmap`). It takes a :class:`~tsvpov.model.build.Groom` and hands on
:class:`~.shading.StrandColors`, baked per sample, for the scene.
"""
