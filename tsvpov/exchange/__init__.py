"""Built hair out to other tools and back: a groom written in the format its file name says
(:mod:`.formats`): every array as ``.npz`` (:mod:`.npz`), Cem Yuksel's ``.hair``
(:mod:`.hair`), ``.obj`` polylines (:mod:`.obj`) and USD curves with the head and
animations as time samples (:mod:`.usd`). Curves come back in as a hairstyle's guides
(:mod:`tsvpov.style.guides` reads USD, OBJ and ``.hair``).
"""
