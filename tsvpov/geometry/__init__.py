"""Geometry the model is made of, and nothing of hair yet: C¹ interpolating curves through
points (:mod:`.lagrange`; the boundary curves, tooth paths and strands of the paper), Coons
patches from four boundary curves (:mod:`.coons`, Appendix A), head meshes and ray casts
against them (:mod:`.head`), and rigid poses (:mod:`.pose`). It hands on curves, surfaces
``S(s, t)`` with their derivatives and normals, and meshes.
"""
