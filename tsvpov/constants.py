"""Tolerances and fixed numbers, named once."""

#: §3.1: Z(u) below the tooth tip. It only has to keep R/Z finite: with clamping
#: (READING-NOTES 1) any |R|/ε beyond 1 gives pickup probability 0.
TOOTH_EPSILON = 1e-12

#: Boundary curve corners closer than this, relative to the hairstyle's size, meet.
CORNER_TOLERANCE = 1e-6

#: A patch whose normal length |dS/ds × dS/dt| falls below this, relative to the
#: square of its size, has no usable normal there (collapsed edge or zero area).
DEGENERATE_NORMAL = 1e-9

#: Samples per parameter direction when a patch is checked for degeneracy.
DEGENERACY_SAMPLES = 17

#: Samples along t when the gaps between tooth paths are checked.
TOOTH_GAP_SAMPLES = 129

#: Seed-sequence spawn keys: randomness of each stage is drawn from its own stream,
#: so changing one stage (say, adding a comb pass) leaves the others' draws alone.
STREAM_INITIAL = 0
STREAM_COMB = 1
STREAM_SHADOW = 2

#: The largest number of segments one strand may have in a .hair file (uint16 count).
HAIR_MAX_SEGMENTS = 65535

#: Strand samples mapped to world space per chunk: large enough to amortise numpy's
#: per-call cost, small enough that temporaries are reused rather than page-faulted in.
WORLD_CHUNK = 1 << 15
