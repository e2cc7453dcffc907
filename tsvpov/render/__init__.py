"""The render stage, §4.3 and §6: shaded strands → POV-Ray scene → image.
:mod:`.options` says how (:class:`~.options.RenderOptions`), :mod:`.still` composes build,
shade, scene and trace for a still or a frame, :mod:`.pov` writes the scene and runs POV-Ray
in its sandbox, :mod:`.trace` traces a written scene in every antialiasing pass,
:mod:`.folder` renders a scene folder from elsewhere through a checked private copy, and
:mod:`.image` reads and writes images (OpenImageIO). It hands on image files.
"""
